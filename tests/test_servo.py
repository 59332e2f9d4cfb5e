"""The station's joint servos on their own: the arm started off its reference settles back as
the critically damped loop the README describes (150 rad/s on every joint).

The plant's step is semi-implicit Euler and the computed torque gives it exactly the servo's
acceleration vd = kp (q_ref - q) + kd (v_ref - v), so the error e = q - q_ref, ev = v - v_ref
follows the discrete recurrence

    ev[n+1] = ev[n] - h (kp e[n] + kd ev[n]),    e[n+1] = e[n] + h ev[n+1],

with kp = omega^2, kd = 2 omega. The tests compare the simulation with that recurrence, step by
step, to rounding. The continuous loop's closed form, (e0 + (v0 + omega e0) t) exp(-omega t),
differs from it by order omega h = 0.15 (the explicit step takes 30 % off a velocity error in
its first step), too loose a check for a loop that is exact by construction: it is used only
for the settling time, to within a few steps.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig

# The README: the PD term's natural frequency, critically damped, the same for every joint.
OMEGA = 150.0
ZETA = 1.0
Q_REF = np.array([0.322, -0.855, -0.021, 0.0, 0.877, 0.322])
# Off the reference on some joints in position, on others in velocity, on one in both (its
# velocity towards the reference, but slower than omega times the error, so no crossing).
POSITION_ERROR = np.array([0.01, 0.0, -0.02, 0.005, 0.0, 0.0])
VELOCITY_ERROR = np.array([0.0, 0.3, 0.1, 0.0, -0.2, 0.0])
STEPS = 300


def _recurrence(h, steps):
    """The errors (steps + 1, 6) of the discrete loop from the start, positions and velocities."""
    kp, kd = OMEGA**2, 2.0 * ZETA * OMEGA
    e, ev = POSITION_ERROR.copy(), VELOCITY_ERROR.copy()
    positions, velocities = [e.copy()], [ev.copy()]
    for _ in range(steps):
        ev = ev - h * (kp * e + kd * ev)
        e = e + h * ev
        positions.append(e.copy())
        velocities.append(ev.copy())
    return np.array(positions), np.array(velocities)


def _simulate_off_reference(command, steps):
    """The arm started off a reference moving at `command`; the errors at every step."""
    station = MakeArmStation(StationConfig(interface="velocity"))
    h = station.plant().time_step()
    context = station.CreateDefaultContext()
    SetArmPositions(station, context, Q_REF)
    # The reference at Q_REF moving at `command` (its last command is `command` too, so the
    # servo's feed-forward acceleration is zero); the plant off it.
    servo = station.GetSubsystemByName("servo")
    reference = servo.GetSubsystemByName("reference")
    servo_context = station.GetMutableSubsystemContext(servo, context)
    servo.GetMutableSubsystemContext(reference, servo_context).SetDiscreteState(
        np.concatenate([Q_REF, command]))
    plant = station.plant()
    plant_context = station.GetMutableSubsystemContext(plant, context)
    plant.SetPositions(plant_context, Q_REF + POSITION_ERROR)
    plant.SetVelocities(plant_context, command + VELOCITY_ERROR)
    station.GetInputPort("arm.velocity").FixValue(context, command)
    simulator = Simulator(station, context)
    positions, velocities = [POSITION_ERROR.copy()], [VELOCITY_ERROR.copy()]
    # (AdvanceTo(n h) returns with the plant's state after n steps, the update at n h pending.)
    for n in range(1, steps + 1):
        simulator.AdvanceTo(n * h)
        q = station.GetOutputPort("arm.position_measured").Eval(context)
        v = station.GetOutputPort("arm.velocity_estimated").Eval(context)
        # The reference at step n, integrated exactly: Q_REF + n h command.
        positions.append(q - (Q_REF + n * h * command))
        velocities.append(v - command)
    return h, np.array(positions), np.array(velocities)


@pytest.mark.parametrize("command", [np.zeros(6), np.array([0.4, -0.3, 0.5, 1.0, -0.6, 0.8])])
def test_error_decays_as_the_critically_damped_loop(command):
    # 0.3 s of simulation (300 steps): the errors are down to rounding well before.
    h, positions, velocities = _simulate_off_reference(command, STEPS)
    assert h == pytest.approx(1e-3)
    expected_positions, expected_velocities = _recurrence(h, STEPS)
    # The computed torque cancels the arm's dynamics to rounding, moving or not (the second
    # command swings every joint, so Coriolis and inertia change along the way).
    np.testing.assert_allclose(positions, expected_positions, rtol=0, atol=1e-13)
    np.testing.assert_allclose(velocities, expected_velocities, rtol=0, atol=1e-11)


def test_settles_without_overshoot():
    h, positions, velocities = _simulate_off_reference(np.zeros(6), STEPS)
    # The discrete loop's poles (of the recurrence's matrix on [e; ev]) are real and in (0, 1):
    # no ringing, so no joint's error changes sign, and once past its peak it only shrinks.
    kp, kd = OMEGA**2, 2.0 * ZETA * OMEGA
    transition = np.array([[1 - h * h * kp, h * (1 - h * kd)], [-h * kp, 1 - h * kd]])
    poles = np.linalg.eigvals(transition)
    assert np.all(np.isreal(poles)) and np.all((0 < poles.real) & (poles.real < 1))
    for joint in range(6):
        error = positions[:, joint]
        start = POSITION_ERROR[joint] if POSITION_ERROR[joint] else VELOCITY_ERROR[joint]
        assert np.all(error * np.sign(start) >= -1e-15), f"joint {joint + 1} overshoots"
        peak = np.argmax(np.abs(error))
        assert np.all(np.diff(np.abs(error[peak:])) <= 1e-15), f"joint {joint + 1} rings"
    # Settled: each joint's error within 2 % of its largest at about the continuous loop's 2 %
    # time, from its closed form (e0 + (v0 + omega e0) t) exp(-omega t). The explicit step
    # settles a little later (measured 2 to 3 steps on these joints): allowed 5 steps.
    t = np.arange(0.0, STEPS * h, 1e-6)
    for joint in range(6):
        e0, v0 = POSITION_ERROR[joint], VELOCITY_ERROR[joint]
        if e0 == 0 and v0 == 0:
            continue
        closed_form = np.abs((e0 + (v0 + OMEGA * e0) * t) * np.exp(-OMEGA * t))
        continuous = t[np.nonzero(closed_form > 0.02 * closed_form.max())[0][-1]]
        error = np.abs(positions[:, joint])
        simulated = h * (np.nonzero(error > 0.02 * error.max())[0][-1] + 1)
        assert continuous - h <= simulated <= continuous + 5 * h, f"joint {joint + 1}"
    # Down to rounding by 0.3 s.
    assert np.abs(positions[-1]).max() <= 1e-12 and np.abs(velocities[-1]).max() <= 1e-10


def test_station_default_is_the_documented_loop():
    # The recurrence above uses the README's numbers; the station must be built with them.
    config = StationConfig()
    assert (config.servo_frequency, config.damping_ratio) == (OMEGA, ZETA)
    assert config.acceleration_feedforward
