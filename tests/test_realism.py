"""The realism profiles: loading and refusing them, the command stream, the encoder, the effort
limits, the PID servo, reproducibility from the seed, and the labs under them.

Every figure is checked against something computed independently of the station: the step at
which a stream sample must arrive, the multiple of the encoder's step a position rounds to,
the SDF's effort limits, the PID's steady state under gravity from Drake's own gravity torque,
and a second run from the same seed.
"""

import numpy as np
import pytest
import yaml
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from anno_drake.arm.realism import (
    LoadRealism,
    ProfileNames,
    ProfilePath,
    RealismConfig,
    RealismResults,
)
from anno_drake.arm.scenario import LoadLabScenario
from anno_drake.arm.station import (
    EffortLimits,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)
from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError

Q_POSE = np.array([0.322, -0.855, -0.021, 0.0, 0.877, 0.322])
SDF_EFFORT_LIMITS = np.array([30.0, 30.0, 30.0, 10.0, 10.0, 10.0])


def _Profile(name: str) -> dict:
    return yaml.safe_load(ProfilePath(name).read_text())


def _Realism(**fields) -> RealismConfig:
    return LoadTypedYaml(RealismConfig, text=yaml.safe_dump(fields), what="realism profile")


# --- loading and refusing -------------------------------------------------------------------


def test_every_shipped_profile_loads_with_its_name():
    assert set(ProfileNames()) >= {"ideal", "course", "servo", "servo_stiff", "noisy"}
    for name in ProfileNames():
        config = LoadRealism(name)
        assert config.profile == name
    assert LoadRealism("ideal") == RealismConfig()
    course, servo, noisy = LoadRealism("course"), LoadRealism("servo"), LoadRealism("noisy")
    assert (course.servo, course.control_rate, course.command_rate) == ("computed_torque",
                                                                        300.0, 100.0)
    # The vendor's trajectory controller gains.
    assert (servo.servo, servo.pid.kp, servo.pid.ki, servo.pid.kd, servo.pid.integral_clamp) == (
        "pid", [100.0] * 6, [1.0] * 6, [1.0] * 6, [1.0] * 6)
    assert noisy.servo == "pid" and noisy.command_delay_steps > 0
    assert noisy.encoder_resolution > 0 and noisy.position_noise > 0
    assert noisy.velocity_noise > 0 and 0 < noisy.command_rate < 1000


@pytest.mark.parametrize("fields, named", [
    ({"servo": "pidd"}, "realism.servo"),
    ({"command_rate": -1.0}, "realism.command_rate"),
    ({"command_rate": 5000.0}, "realism.command_rate"),
    ({"control_rate": float("nan")}, "realism.control_rate"),
    ({"command_jitter": 0.001}, "realism.command_jitter"),
    ({"command_rate": 100.0, "command_jitter": 0.006}, "realism.command_jitter"),
    ({"command_delay_steps": -2}, "realism.command_delay_steps"),
    ({"pid": {"kd": [1.0, 1.0, 1.0, 1.0, 1.0, -1.0]}}, "realism.pid.kd[5] (joint 6)"),
    ({"pid": {"kp": [1.0, 2.0]}}, "realism.pid.kp"),
    ({"encoder_resolution": -1e-3}, "realism.encoder_resolution"),
    ({"velocity_noise": float("inf")}, "realism.velocity_noise"),
    ({"payload_mass": -0.1}, "realism.payload_mass"),
    ({"mass_scale": 0.0}, "realism.mass_scale"),
    ({"coulomb_velocity": 0.0}, "realism.coulomb_velocity"),
    ({"seed": -3}, "realism.seed"),
    ({"profile": ""}, "realism.profile"),
])
def test_a_bad_field_is_refused_in_one_line_naming_it(fields, named):
    with pytest.raises(ScenarioError) as error:
        _Realism(**fields).check(1e-3)
    message = str(error.value)
    assert named in message and "\n" not in message


def test_the_scenario_refuses_a_bad_realism_field_and_an_unknown_one():
    with pytest.raises(ScenarioError, match=r"realism\.mass_scale"):
        LoadLabScenario(overrides=["{realism: {mass_scale: -1}}"])
    with pytest.raises(ScenarioError, match=r"unknown field 'realism\.noise'"):
        LoadLabScenario(overrides=["{realism: {noise: 0.1}}"])
    with pytest.raises(ScenarioError, match=r"unknown realism profile 'nosiy'"):
        ProfilePath("nosiy")


def test_the_command_line_names_the_profile_and_the_seed(tmp_path):
    from anno_drake.cli import ScenarioOverrides

    class Args:
        scenario_text, realism, seed, time_step, duration = [], "course", 7, None, None

    scenario = LoadLabScenario(overrides=ScenarioOverrides(Args()))
    assert RealismResults(scenario) == {"realism": "course", "seed": 7}
    assert scenario.realism.control_rate == 300.0
    # A file of the user's that names no profile is named after the file.
    mine = tmp_path / "my_arm.yaml"
    mine.write_text("servo: pid\npayload_mass: 0.2\n")
    Args.realism, Args.seed = str(mine), None
    scenario = LoadLabScenario(overrides=ScenarioOverrides(Args()))
    assert RealismResults(scenario) == {"realism": "my_arm", "seed": 0}
    assert scenario.realism.payload_mass == 0.2


# --- the station's parts ---------------------------------------------------------------------


class _Log:
    """Values read at every step, as a VectorLog reads them: sample_times() and data()."""

    def __init__(self):
        self.times, self.values = [], []

    def sample_times(self):
        return np.array(self.times)

    def data(self):
        return np.array(self.values).T


def _SimulateStation(realism: RealismConfig, command, duration: float,
                     interface: str = "velocity", q0=Q_POSE, ports=("arm.state_estimated",)):
    """The station under `command` (a PiecewisePolynomial or a constant), read at every step:
    ({port: log}, the plant's own state's log). (The plant's state is read from its context,
    the truth the station's measured ports are compared with.)"""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(
        StationConfig(interface=interface), realism=realism))
    if isinstance(command, PiecewisePolynomial):
        source = builder.AddSystem(TrajectorySource(command))
    else:
        source = builder.AddSystem(ConstantVectorSource(np.asarray(command, dtype=float)))
    builder.Connect(source.get_output_port(), station.GetInputPort(f"arm.{interface}"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    station_context = station.GetMyMutableContextFromRoot(context)
    SetArmPositions(station, station_context, q0)
    plant = station.plant()
    plant_context = plant.GetMyContextFromRoot(context)
    logs, plant_log = {port: _Log() for port in ports}, _Log()

    def read(root_context):
        time = root_context.get_time()
        for port, log in logs.items():
            log.times.append(time)
            log.values.append(station.GetOutputPort(port).Eval(station_context).copy())
        plant_log.times.append(time)
        plant_log.values.append(plant.GetPositionsAndVelocities(plant_context).copy())
        return EventStatus.DidNothing()

    simulator = Simulator(diagram, context)
    simulator.set_monitor(read)
    simulator.AdvanceTo(duration)
    return station, logs, plant_log


def _Chirp(duration: float, amplitude: float = 0.5) -> PiecewisePolynomial:
    times = np.linspace(0.0, duration, 41)
    values = amplitude * np.sin(np.outer(np.arange(1, 7), times) * 3.0)
    return PiecewisePolynomial.FirstOrderHold(times, values)


def test_the_stream_delivers_at_its_arrival_steps_late_by_its_delay():
    # A command that changes at every step (its value is the time), read by the stream: what
    # the servos move at is the command of the step the last sample arrived at, d steps late.
    h, rate, delay = 1e-3, 100.0, 3
    realism = _Realism(command_rate=rate, command_delay_steps=delay)
    duration = 0.2
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.tile([[0.0, 1.0]], (6, 1)))
    _, logs, _ = _SimulateStation(realism, ramp, duration,
                                  ports=("arm.velocity_commanded",))
    log = logs["arm.velocity_commanded"]
    times, delivered = log.sample_times(), log.data()[0]
    for time, value in zip(times, delivered):
        step = int(round(time / h))
        # Updated at step n - 1 (the stream's state), so the servos read it at step n.
        arrival_step = step - 1 - delay
        if arrival_step < 0:
            assert value == 0.0
            continue
        last_sample_step = int(np.floor(arrival_step * h * rate + 1e-9) / rate / h + 0.5)
        assert value == pytest.approx(last_sample_step * h, abs=1e-12), time


def test_jitter_moves_arrivals_within_its_bound_and_the_seed_fixes_them():
    h, rate, jitter = 1e-3, 100.0, 0.003
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.tile([[0.0, 1.0]], (6, 1)))

    def arrivals(seed):
        realism = _Realism(command_rate=rate, command_jitter=jitter, seed=seed)
        _, logs, _ = _SimulateStation(realism, ramp, 0.5, ports=("arm.velocity_commanded",))
        values = logs["arm.velocity_commanded"].data()[0]
        return np.unique(np.round(values[values > 0] / h).astype(int))

    first, again, other = arrivals(1), arrivals(1), arrivals(2)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    # Sample k arrives within the jitter of k / rate (in steps, one step of rounding).
    nominal = np.round(first * h * rate) / rate / h
    offsets = first - nominal
    assert np.all(np.abs(offsets) <= jitter / h + 1)
    assert np.ptp(offsets) >= 2  # it does jitter


def test_the_control_loop_holds_the_command_between_its_ticks():
    # Gazebo's 300 Hz loop over 1 ms steps: the command the reference moves at changes only at
    # the steps on or after k / 300 s.
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.tile([[0.0, 1.0]], (6, 1)))
    _, logs, _ = _SimulateStation(_Realism(control_rate=300.0), ramp, 0.1,
                                  ports=("arm.velocity_commanded",))
    values = logs["arm.velocity_commanded"].data()[0]
    changes = np.flatnonzero(np.diff(values)) + 1
    expected = [int(np.ceil(k / 300.0 / 1e-3 - 1e-9)) + 1 for k in range(1, 30)]
    np.testing.assert_array_equal(changes, [step for step in expected if step < len(values)])


def test_the_encoder_rounds_to_its_step_and_its_noise_has_its_spread():
    resolution = 2 * np.pi / 4096
    _, logs, plant = _SimulateStation(_Realism(encoder_resolution=resolution), _Chirp(0.3),
                                      0.3)
    measured, true = logs["arm.state_estimated"].data(), plant.data()
    np.testing.assert_allclose(measured[:6], np.round(true[:6] / resolution) * resolution,
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(measured[6:], true[6:])
    sigma_q, sigma_v = 2e-4, 0.01
    _, logs, plant = _SimulateStation(
        _Realism(position_noise=sigma_q, velocity_noise=sigma_v, seed=5), _Chirp(2.0), 2.0)
    noise = logs["arm.state_estimated"].data() - plant.data()
    # 2001 samples a joint: the sample deviation is within 5 % of sigma (its own spread 1.6 %).
    assert np.std(noise[:6], axis=1) == pytest.approx(np.full(6, sigma_q), rel=0.05)
    assert np.std(noise[6:], axis=1) == pytest.approx(np.full(6, sigma_v), rel=0.05)
    assert abs(np.mean(noise[:6])) < 4 * sigma_q / np.sqrt(noise[:6].size)


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    noisy = LoadRealism("noisy")

    def run(seed):
        noisy.seed = seed
        _, logs, plant = _SimulateStation(noisy, _Chirp(0.5), 0.5)
        return logs["arm.state_estimated"].data(), plant.data()

    (measured_a, true_a), (measured_b, true_b) = run(11), run(11)
    np.testing.assert_array_equal(measured_a, measured_b)
    np.testing.assert_array_equal(true_a, true_b)
    measured_c, _ = run(12)
    assert not np.array_equal(measured_a, measured_c)


def test_effort_limits_come_from_the_sdf_and_the_actuators_saturate():
    station = MakeArmStation()
    np.testing.assert_array_equal(
        EffortLimits(station.plant(), station.plant().GetModelInstanceByName("anno")),
        SDF_EFFORT_LIMITS)
    for realism in (RealismConfig(), LoadRealism("servo")):
        # The reference far from the arm at rest: the servo asks for far more than the joints
        # have.
        station = MakeArmStation(StationConfig(interface="velocity"), realism=realism)
        context = station.CreateDefaultContext()
        SetArmPositions(station, context, np.zeros(6))
        station.plant().SetPositions(station.GetMutableSubsystemContext(station.plant(), context),
                                     [0.5, -0.5, 0.5, -0.5, 0.5, -0.5])
        station.GetInputPort("arm.velocity").FixValue(context, np.zeros(6))
        demanded = station.GetOutputPort("arm.torque_commanded").Eval(context)
        applied = station.GetOutputPort("arm.torque_measured").Eval(context)
        assert np.all(np.abs(applied) <= SDF_EFFORT_LIMITS * (1 + 1e-12)), realism.profile
        beyond = np.abs(demanded) > SDF_EFFORT_LIMITS
        assert np.sum(beyond) >= 4, realism.profile
        np.testing.assert_array_equal(np.sign(applied[beyond]), np.sign(demanded[beyond]))
        if realism.servo == "computed_torque":
            np.testing.assert_allclose(np.abs(applied[beyond]), SDF_EFFORT_LIMITS[beyond],
                                       rtol=1e-12)
            # Within the limits a torque passes unchanged, to the bit.
            np.testing.assert_array_equal(applied[~beyond], demanded[~beyond])
        else:
            # The pid servo clips its actuation to +-L (the arm at rest); the joint gets that
            # less its implicit damping on the step's end velocity, which the saturated torque
            # itself raises: L - D |v+|, short of L by most on the light wrist joints (the
            # clip and the torque delivered are checked exactly in test_servo_pid.py).
            assert np.all(np.abs(applied[beyond]) < SDF_EFFORT_LIMITS[beyond])
            assert np.all(np.abs(applied[beyond][:3]) > 0.9 * SDF_EFFORT_LIMITS[beyond][:3])


def _SagAtRest(realism: RealismConfig, duration: float):
    """The arm's positions after `duration` at rest at home, and Drake's gravity torque there."""
    _, _, plant_log = _SimulateStation(realism, np.zeros(6), duration, q0=np.zeros(6))
    q = plant_log.data()[:6, -1]
    plant = MakeArmStation().plant()
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    return q, plant.CalcGravityGeneralizedForces(plant_context)  # tau_g: tau + tau_g = 0


def test_the_pid_holds_against_gravity_with_its_integral_clamped():
    # At rest under a PID on effort, kp (q_ref - q) + z = -tau_g(q), with q_ref = 0 here: without
    # the integral term the P term alone holds the load; with a fast integral term clamped at
    # 1 N m, the clamp takes 1 N m of it on the loaded joints.
    servo = LoadRealism("servo")
    kp = np.asarray(servo.pid.kp)
    servo.pid.ki = [0.0] * 6
    q, gravity = _SagAtRest(servo, 4.0)
    np.testing.assert_allclose(-q, -gravity / kp, rtol=1e-4, atol=1e-12)
    assert np.max(np.abs(q)) > 1e-2  # it does sag: no model feed-forward
    servo.pid.ki = [50.0] * 6
    q, gravity = _SagAtRest(servo, 6.0)
    clamp = np.asarray(servo.pid.integral_clamp)
    loaded = np.abs(gravity) > 1.2 * clamp
    assert np.sum(loaded) >= 2
    np.testing.assert_allclose(-q[loaded], (-gravity - np.sign(-gravity) * clamp)[loaded] / kp[
        loaded], rtol=1e-4)
    # The stiffer set's larger clamp takes the whole load: no sag left.
    # (its integral takes the sag out with a time constant kp / ki = 0.5 s: e^-8 in 4 s).
    q, _ = _SagAtRest(LoadRealism("servo_stiff"), 4.0)
    assert np.max(np.abs(q)) < 1e-6


def test_model_error_is_the_plants_not_the_servos():
    # A payload the computed torque does not know of: the arm sags off its reference until the
    # PD term's error pays for the payload's weight; without one it stays on it to rounding.
    ideal = _SimulateStation(RealismConfig(), np.zeros(6), 0.5, q0=Q_POSE)[2].data()
    loaded = _SimulateStation(_Realism(payload_mass=0.3, mass_scale=1.2), np.zeros(6), 0.5,
                              q0=Q_POSE)[2].data()
    assert np.max(np.abs(ideal[:6, -1] - Q_POSE)) < 1e-12
    assert np.max(np.abs(loaded[:6, -1] - Q_POSE)) > 1e-4
    # Viscous friction slows a joint the velocity interface moves: the PD term pays for it.
    moving = _SimulateStation(_Realism(viscous_friction=[0.5] * 6,
                                       coulomb_friction=[0.2, 0.2, 0.2, 0.0, 0.0, 0.0]),
                              np.full(6, 0.5), 0.5, q0=Q_POSE)[2].data()
    assert np.max(np.abs(moving[6:, -1] - 0.5)) > 1e-4


def test_coulomb_friction_too_steep_for_the_step_is_refused():
    with pytest.raises(ValueError, match=r"coulomb_velocity must be at least"):
        MakeArmStation(realism=_Realism(coulomb_friction=[0.0] * 5 + [0.01]))


# --- the labs under the profiles -------------------------------------------------------------


def _Scenario(profile: str, **changes):
    fields = _Profile(profile)
    fields.update(changes)
    return LoadLabScenario(overrides=[yaml.safe_dump({"realism": fields})])


def test_lab2_under_the_vendor_servo_closed_loop_beats_open_loop():
    from anno_drake.labs.lab2_velocity import RunLab2

    # K = 2: the vendor's d = 1 leaves joint 2's servo a resonance near 28 rad/s with damping
    # ratio 0.14, where the lab's default K = 10 integrating loop has a gain above 1 and
    # oscillates (the README's realism section gives both figures).
    results = RunLab2(gain=2.0, scenario=_Scenario("servo"))
    assert results["realism"] == "servo"
    assert results["open_loop_stop_error"] > 5e-3  # the servo's sag, uncorrected
    assert results["stop_error"] < 2e-4
    assert results["stop_error"] < results["open_loop_stop_error"] / 50


# The servo's demand, before the actuators saturate it, at every step of each lab's own nominal
# run: the ideal profile never needs the saturation (so its figures are unchanged by it). The
# runs are the ones test_lab1.py ... test_lab4.py check the figures of, simulated once in
# conftest.py under its torque monitor (`TrackPeakTorques`); of Labs 2 and 4 both the
# closed-loop and the open-loop run.


def _WithinTheEffortLimits(nominal):
    assert np.all(nominal.peak_torque < SDF_EFFORT_LIMITS), nominal.peak_torque
    assert np.max(nominal.peak_torque) > 0.5  # the monitor did read the servo


def test_the_ideal_lab1_stays_within_the_effort_limits(lab1_nominal):
    _WithinTheEffortLimits(lab1_nominal)


def test_the_ideal_lab2_stays_within_the_effort_limits(lab2_nominal):
    _WithinTheEffortLimits(lab2_nominal)


def test_the_ideal_lab3_stays_within_the_effort_limits(lab3_nominal):
    _WithinTheEffortLimits(lab3_nominal)


def test_the_ideal_lab4_stays_within_the_effort_limits(lab4_nominal):
    _WithinTheEffortLimits(lab4_nominal)


def test_the_ideal_lab5_stays_within_the_effort_limits(track_peak_torques):
    from anno_drake.bell.scenario import LoadLab5Scenario
    from anno_drake.labs import lab5_bell

    peak = track_peak_torques(lab5_bell)
    # 20 s instead of 100: the approach, two swings and a return, each segment of the periodic
    # motion once (the later cycles repeat them).
    results = lab5_bell.RunLab5(LoadLab5Scenario(), duration=20.0)
    assert results["strikes"] == 2
    assert np.all(peak < SDF_EFFORT_LIMITS), peak
    assert np.max(peak) > 0.5


def test_a_lab_under_noisy_gives_the_same_figures_from_the_same_seed():
    from anno_drake.arm.limits import (
        COURSE_ACCELERATION_LIMIT,
        COURSE_VELOCITY_LIMIT,
        MotionLimits,
    )
    from anno_drake.labs.lab3_trajectory import RunLab3

    keys = ("waypoints", "max_joint_tracking_error", "max_velocity_ratio",
            "max_acceleration_ratio", "realism", "seed")
    # Lab 3 on twice the course's speed limits and four times its acceleration limits: the
    # same path in half the time (4.5 s instead of 9.0), which is all a repeat needs.
    faster = MotionLimits(velocity=(2 * COURSE_VELOCITY_LIMIT).tolist(),
                          acceleration=(4 * COURSE_ACCELERATION_LIMIT).tolist())
    first, again = (RunLab3(faster, scenario=_Scenario("noisy", seed=4)) for _ in range(2))
    assert first["via_times"][-1] == pytest.approx(8.975 / 2, abs=1e-3)
    assert (first["realism"], first["seed"]) == ("noisy", 4)
    for key in keys:
        assert repr(first[key]) == repr(again[key]), key
    # The noise is there: the arm tracks its plan far worse than the ideal's 1e-8 rad.
    assert first["max_joint_tracking_error"] > 1e-4


@pytest.mark.parametrize("argv, message", [
    (["--realism", "nosiy"], "error: argument --realism: unknown realism profile 'nosiy'"),
    (["--realism", "servo", "--scenario-text", "{realism: {seed: -1}}"],
     "error: realism.seed must be a whole number"),
    (["--seed", "-4"], "argument --seed: must be in [0, 2^63)"),
])
def test_a_lab_script_refuses_a_bad_realism_option_in_one_line(argv, message, capsys):
    from lab_scripts import LoadScript

    from anno_drake.cli import EXIT_BAD_INPUT

    try:
        status = LoadScript("lab2_velocity").main(argv + ["--quiet"])
    except SystemExit as exit:  # argparse's own refusals
        status = exit.code
    assert status == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_a_profile_file_with_a_bad_field_is_refused_naming_the_option(tmp_path, capsys):
    from lab_scripts import LoadScript

    bad = tmp_path / "bad.yaml"
    bad.write_text("servo: pid\npid: {kd: [1, 1, 1, 1, 1, 0]}\n")
    assert LoadScript("lab2_velocity").main(["--realism", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("error: argument --realism: realism.pid.kd[5] (joint 6) must be a positive "
                   "finite number, got 0.0")
