"""The `pid` servo of the `servo`, `servo_stiff` and `noisy` profiles: a PID on the state at the
end of each step, built as an explicit actuation plus joint damping kd + h kp that the plant
applies implicitly, and its effort clip on the total torque.

With the plant's step q+ = q + h v+, the PID on the end-of-step state is

    kp (q_ref + h u - q+) + kd (u - v+) + z = a - D v+,
    a = kp (q_ref + h u - q) + kd u + z,    D = kd + h kp,

and the plant's step with joint damping D is M (v+ - v) = h (a + tau_g - C v - D v+), M, C v
and tau_g at the start of the step. The tests compute that step by hand from Drake's multibody
functions (the mass matrix, the bias and gravity terms: none of them the discrete solver), and
compare the servo with Drake's own implicit PD (the actuators' PD gains, which SAP solves as
constraints), which it replaces.
"""

import re

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from anno_drake.arm.realism import LoadRealism
from anno_drake.arm.station import (
    AddAnnoArm,
    DefaultPlantConfig,
    MakeArmStation,
    PidJointDamping,
    SetArmPositions,
    StationConfig,
)

H = 1e-3
Q_REF = np.array([0.322, -0.855, -0.021, 0.0, 0.877, 0.322])
POSITION_ERROR = np.array([0.004, -0.003, 0.002, 0.01, -0.008, 0.02])
VELOCITY = np.array([0.2, -0.1, 0.3, -0.4, 0.5, 0.6])
COMMAND = np.array([0.1, 0.2, -0.1, 0.3, -0.2, 0.4])
INTEGRAL = np.array([0.5, -0.7, 0.3, -0.05, 0.02, 0.01])
EFFORT_LIMITS = np.array([30.0, 30.0, 30.0, 10.0, 10.0, 10.0])


def _Gains(realism):
    return (np.asarray(realism.pid.kp, dtype=float), np.asarray(realism.pid.ki, dtype=float),
            np.asarray(realism.pid.kd, dtype=float),
            np.asarray(realism.pid.integral_clamp, dtype=float))


def _Station(realism, q, v, command, integral, q_ref=Q_REF, time_step=H):
    """A velocity-interface station under `realism` at (q, v), its reference at q_ref moving at
    `command` (its last command too, so the rate limit passes it unchanged), the integral term
    at `integral`, the command fixed: (station, its context)."""
    station = MakeArmStation(StationConfig(interface="velocity"),
                             plant_config=DefaultPlantConfig(time_step), realism=realism)
    context = station.CreateDefaultContext()
    SetArmPositions(station, context, q_ref)
    servo = station.GetSubsystemByName("servo")
    servo_context = station.GetMutableSubsystemContext(servo, context)
    # The reference's state is [q_ref; u_prev; z] (the pid servo's integral term is kept there).
    servo.GetMutableSubsystemContext(servo.GetSubsystemByName("reference"),
                                     servo_context).SetDiscreteState(
        np.concatenate([q_ref, command, integral]))
    plant = station.plant()
    plant_context = station.GetMutableSubsystemContext(plant, context)
    plant.SetPositions(plant_context, q)
    plant.SetVelocities(plant_context, v)
    station.GetInputPort("arm.velocity").FixValue(context, command)
    return station, context


def _HandStep(plant, plant_context, actuation, damping, h):
    """v+ of the plant's step by hand: M (v+ - v) = h (a + tau_g - C v - D v+)."""
    M = plant.CalcMassMatrix(plant_context)
    forces = (actuation + plant.CalcGravityGeneralizedForces(plant_context)
              - plant.CalcBiasTerm(plant_context))
    v = plant.GetVelocities(plant_context)
    return v + np.linalg.solve(M + h * np.diag(damping), h * (forces - damping * v))


@pytest.mark.parametrize("profile", ["servo", "servo_stiff"])
def test_one_step_is_the_pid_on_the_end_of_step_state(profile):
    realism = LoadRealism(profile)
    kp, _, kd, _ = _Gains(realism)
    q0 = Q_REF + POSITION_ERROR
    station, context = _Station(realism, q0, VELOCITY, COMMAND, INTEGRAL)
    plant = station.plant()
    plant_context = station.GetSubsystemContext(plant, context)
    damping = kd + H * kp
    np.testing.assert_array_equal(PidJointDamping(realism, H), damping)
    actuation = kp * (Q_REF + H * COMMAND - q0) + kd * COMMAND + INTEGRAL
    assert np.all(np.abs(actuation - damping * VELOCITY) < EFFORT_LIMITS)  # no clip here
    v_next = _HandStep(plant, plant_context, actuation, damping, H)
    # What the station reports for the step about to be taken: the demand on the state at its
    # start, and the torque the joints get, the PID on the state at its end.
    demanded = station.GetOutputPort("arm.torque_commanded").Eval(context)
    delivered = station.GetOutputPort("arm.torque_measured").Eval(context).copy()
    np.testing.assert_allclose(demanded, kp * (Q_REF - q0) + kd * (COMMAND - VELOCITY)
                               + INTEGRAL, rtol=1e-14, atol=1e-13)
    Simulator(station, context).AdvanceTo(H)
    q1, v1 = plant.GetPositions(plant_context), plant.GetVelocities(plant_context)
    # The plant's step is the implicit one, to rounding (the joints' speeds change by 0.1 to
    # 60 rad/s in the step, the wrist's light joints the most).
    assert np.max(np.abs(v1 - VELOCITY)) > 1.0
    np.testing.assert_allclose(v1, v_next, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(q1, q0 + H * v1, rtol=0, atol=1e-15)
    end_of_step_pid = kp * (Q_REF + H * COMMAND - q1) + kd * (COMMAND - v1) + INTEGRAL
    np.testing.assert_allclose(delivered, end_of_step_pid, rtol=1e-10, atol=1e-11)


def test_a_run_follows_the_hand_integrated_servo():
    # 200 steps of the whole servo (the reference moving, the integral term integrating and
    # clamped) by hand against the station: the stiff set, its clamp lowered to 0.05 N m so
    # that the integral term reaches it within the run.
    realism = LoadRealism("servo_stiff")
    realism.pid.integral_clamp = [0.05] * 6
    kp, ki, kd, clamp = _Gains(realism)
    damping = kd + H * kp
    q = Q_REF + 10 * POSITION_ERROR
    v = VELOCITY.copy()
    station, context = _Station(realism, q, v, COMMAND, np.zeros(6))
    plant = station.plant()
    plant_context = station.GetSubsystemContext(plant, context)
    hand = plant.CreateDefaultContext()
    q_ref, z = Q_REF.copy(), np.zeros(6)
    simulator = Simulator(station, context)
    clamped = np.zeros(6, dtype=bool)
    for n in range(1, 201):
        plant.SetPositions(hand, q)
        plant.SetVelocities(hand, v)
        actuation = kp * (q_ref + H * COMMAND - q) + kd * COMMAND + z
        actuation = np.clip(actuation, -EFFORT_LIMITS + damping * v,
                            EFFORT_LIMITS + damping * v)
        v_next = _HandStep(plant, hand, actuation, damping, H)
        z_next = z + H * ki * (q_ref - q)
        clamped |= np.abs(z_next) > clamp
        z = np.clip(z_next, -clamp, clamp)
        q, v, q_ref = q + H * v_next, v_next, q_ref + H * COMMAND
        simulator.AdvanceTo(n * H)
        np.testing.assert_allclose(plant.GetPositions(plant_context), q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.GetVelocities(plant_context), v, rtol=0, atol=1e-9)
    assert np.any(clamped)
    # (the error decays: the run is the servo's settling, not a drift of both together)
    assert np.max(np.abs(q - q_ref)) < 0.2 * np.max(np.abs(10 * POSITION_ERROR))


def _SapPd(realism, q0, v0, q_ref, steps):
    """The same arm under Drake's own implicit PD: the actuators' PD gains (SAP solves them as
    constraints), holding q_ref, no actuation; the states after every step (steps, 12)."""
    kp, _, kd, _ = _Gains(realism)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(DefaultPlantConfig(H), builder)
    arm = AddAnnoArm(plant, collision=False)
    # (before the plant is finalized it lists no model's actuators: the arm has them all)
    for joint in range(plant.num_actuators()):
        plant.get_mutable_joint_actuator(JointActuatorIndex(joint)).set_controller_gains(
            PdControllerGains(p=kp[joint], d=kd[joint]))
    plant.Finalize()
    target = builder.AddSystem(ConstantVectorSource(np.concatenate([q_ref, np.zeros(6)])))
    builder.Connect(target.get_output_port(), plant.get_desired_state_input_port(arm))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(arm))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, v0)
    simulator = Simulator(diagram, context)
    states = []
    for n in range(1, steps + 1):
        simulator.AdvanceTo(n * H)
        states.append(plant.GetPositionsAndVelocities(plant_context).copy())
    return np.array(states)


def test_within_the_limits_it_is_drakes_own_implicit_pd():
    # The vendor's gains without the integral term (Drake's PD has none), holding a pose:
    # 300 steps from off the reference, against the same PD as the actuators' own gains.
    realism = LoadRealism("servo")
    realism.pid.ki = [0.0] * 6
    q0, steps = Q_REF + POSITION_ERROR, 300
    expected = _SapPd(realism, q0, VELOCITY, Q_REF, steps)
    station, context = _Station(realism, q0, VELOCITY, np.zeros(6), np.zeros(6))
    plant = station.plant()
    plant_context = station.GetSubsystemContext(plant, context)
    simulator = Simulator(station, context)
    states = []
    for n in range(1, steps + 1):
        simulator.AdvanceTo(n * H)
        states.append(plant.GetPositionsAndVelocities(plant_context).copy())
    states = np.array(states)
    assert np.max(np.abs(expected[:, :6] - Q_REF)) > 1e-3  # it does move under gravity
    # The same step to rounding (measured 1e-16 rad and 2e-14 rad/s over the run, the joints
    # moving at up to 1.8 rad/s).
    np.testing.assert_allclose(states[:, :6], expected[:, :6], rtol=0, atol=1e-13)
    np.testing.assert_allclose(states[:, 6:], expected[:, 6:], rtol=0, atol=1e-11)


def test_the_effort_clip_bounds_the_total_torque():
    # The reference far from the arm, the arm moving: the explicit actuation asks far more
    # than the limits on most joints. The clip bounds it to [-L + D v, L + D v], and the plant
    # passes that on unclipped (the servo's actuation carries D v beyond L).
    realism = LoadRealism("servo")
    kp, _, kd, _ = _Gains(realism)
    damping = kd + H * kp
    q0 = np.array([0.5, -0.5, 0.5, -0.5, 0.5, -0.5])
    # (joints 1, 2 and 5 moving the way the demand pushes, so their bound is beyond L)
    v0 = np.array([-2.0, 1.5, 1.0, 2.5, -3.0, -1.5])
    station, context = _Station(realism, q0, v0, np.zeros(6), np.zeros(6), q_ref=np.zeros(6))
    plant = station.plant()
    plant_context = station.GetSubsystemContext(plant, context)
    explicit = kp * (0.0 - q0)
    expected = np.clip(explicit, -EFFORT_LIMITS + damping * v0, EFFORT_LIMITS + damping * v0)
    clipped = expected != explicit
    assert np.sum(clipped) >= 4
    actuation = plant.get_net_actuation_output_port().Eval(plant_context)
    np.testing.assert_allclose(actuation, expected, rtol=1e-14)
    np.testing.assert_array_equal(actuation[~clipped], explicit[~clipped])  # unchanged
    assert np.max(np.abs(actuation)) > np.max(EFFORT_LIMITS[clipped])  # the plant's clip is off
    delivered = station.GetOutputPort("arm.torque_measured").Eval(context).copy()
    v_next = _HandStep(plant, plant_context, actuation, damping, H)
    np.testing.assert_allclose(delivered, actuation - damping * v_next, rtol=1e-11,
                               atol=1e-11)
    # Where the clip acts the joint gets the limit, off by what the velocity changes in the
    # step: +-L + D (v - v+).
    np.testing.assert_allclose(delivered[clipped], (np.sign(explicit) * EFFORT_LIMITS
                                                    + damping * (v0 - v_next))[clipped],
                               rtol=1e-11, atol=1e-11)
    # The torque commanded is the demand before the limits.
    np.testing.assert_allclose(station.GetOutputPort("arm.torque_commanded").Eval(context),
                               explicit - kd * v0, rtol=1e-14)


def test_the_plant_has_no_pd_constraints_and_the_servo_damping():
    station = MakeArmStation(realism=LoadRealism("servo_stiff"))
    plant = station.plant()
    context = plant.CreateDefaultContext()
    arm = plant.GetModelInstanceByName("anno")
    realism = LoadRealism("servo_stiff")
    kp, _, kd, _ = _Gains(realism)
    damping = [plant.get_joint(index).GetDampingVector(context)[0]
               for index in plant.GetJointIndices(arm) if plant.get_joint(index).num_velocities()]
    np.testing.assert_array_equal(damping, kd + H * kp)
    actuators = [plant.get_joint_actuator(index) for index in plant.GetJointActuatorIndices(arm)]
    assert not any(actuator.has_controller() for actuator in actuators)
    assert all(actuator.effort_limit() == np.inf for actuator in actuators)
    # The ideal station's plant keeps the SDF's limits and no damping.
    ideal = MakeArmStation().plant()
    assert [ideal.get_joint_actuator(index).effort_limit()
            for index in ideal.GetJointActuatorIndices(arm)] == EFFORT_LIMITS.tolist()


def test_coulomb_friction_steepness_counts_the_servo_damping():
    # Joint 6's dry friction against its inertia and its implicit damping, kd + h kp under the
    # pid servo: the least ramp the station accepts, from the message, is h c / (I + h D).
    realism = LoadRealism("servo")
    c = 0.5
    realism.coulomb_friction = [0.0] * 5 + [c]
    realism.coulomb_velocity = 1e-4
    with pytest.raises(ValueError, match=r"coulomb_velocity must be at least") as refused:
        MakeArmStation(realism=realism)
    least = float(re.search(r"at least ([0-9.e+-]+) rad/s", str(refused.value))[1])
    plant = MakeArmStation().plant()
    inertia = plant.CalcMassMatrix(plant.CreateDefaultContext())[5, 5]
    kp, _, kd, _ = _Gains(realism)
    damping = kd[5] + H * kp[5]
    assert least == pytest.approx(H * c / (inertia + H * damping), rel=2e-3)
    # With kd alone (the damping short of h kp) it would be 10 % more.
    assert H * c / (inertia + H * kd[5]) > 1.05 * least
    realism.coulomb_velocity = 1.01 * least
    MakeArmStation(realism=realism)  # accepted just above it
