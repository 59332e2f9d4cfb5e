"""The encoder of Drake's C++ systems against numpy: the same draws and the same rounding.

The measured state of a realism profile with an encoder is the state with q rounded to the
encoder's resolution plus sigma times standard normal draws, 12 a plant step, in blocks of 4096
steps, block b drawn by numpy's Philox generator keyed [seed, 2] at counter b: the draws the
README's `noisy` figures were measured with. Here those draws and that rounding are computed
with numpy from the logged input and compared with the encoder's output bit for bit, at every
step of runs long enough to cross the encoder's table reloads, started late in a long run, and
cut into uneven chunks.
"""

import numpy as np
import pytest
import yaml
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem, LogVectorOutput

from anno_drake.arm.realism import Encoder, LoadRealism, RealismConfig
from anno_drake.arm.station import DefaultPlantConfig, MakeArmStation, StationConfig
from anno_drake.common.yaml_config import LoadTypedYaml

BLOCK = 4096  # steps a draw block
H = 0.002  # Lab 5's plant step


def _Realism(**fields) -> RealismConfig:
    return LoadTypedYaml(RealismConfig, text=yaml.safe_dump(fields), what="realism profile")


def _Draws(seed: int, first_step: int, steps: int) -> np.ndarray:
    """numpy's standard normal draws of steps first_step ... first_step + steps - 1: (steps, 12)."""
    first, last = first_step // BLOCK, (first_step + steps - 1) // BLOCK
    blocks = [np.random.Generator(np.random.Philox(key=[seed, 2], counter=block))
              .standard_normal((BLOCK, 12)) for block in range(first, last + 1)]
    offset = first_step - first * BLOCK
    return np.concatenate(blocks)[offset:offset + steps]


def _Expected(config: RealismConfig, states: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """What the encoder should give for `states` (N, 12) at plant steps `steps` (N,)."""
    measured = states.copy()
    resolution = config.encoder_resolution
    if resolution:
        measured[:, :6] = np.round(states[:, :6] / resolution) * resolution
    sigma = np.repeat([config.position_noise, config.velocity_noise], 6)
    return measured + sigma * _Draws(config.seed, int(steps[0]), len(steps))


def _Signal(builder: DiagramBuilder):
    """A state that is another at every step, C++ only: six rotations of incommensurate angles
    (a discrete linear system), q over +-3 rad and v over +-2 rad/s."""
    angles = np.sqrt([2.0, 3.0, 5.0, 7.0, 11.0, 13.0]) * 0.7
    rotation = np.zeros((12, 12))
    for joint, angle in enumerate(angles):
        c, s = np.cos(angle), np.sin(angle)
        rotation[2 * joint:2 * joint + 2, 2 * joint:2 * joint + 2] = [[c, -s], [s, c]]
    # Output [q; v]: q_j = 3 x_2j, v_j = 2 x_2j+1.
    output = np.zeros((12, 12))
    for joint in range(6):
        output[joint, 2 * joint] = 3.0
        output[6 + joint, 2 * joint + 1] = 2.0
    system = builder.AddSystem(LinearSystem(A=rotation, B=np.zeros((12, 0)), C=output,
                                            D=np.zeros((12, 0)), time_period=H))
    system.configure_default_state(np.tile([1.0, 0.0], 6))
    return system


def _Build(config: RealismConfig):
    """(diagram, encoder, logs of the state and of the measured state, read at every step)."""
    builder = DiagramBuilder()
    signal = _Signal(builder)
    encoder = builder.AddSystem(Encoder(config, H))
    builder.Connect(signal.get_output_port(), encoder.get_input_port())
    state_log = LogVectorOutput(signal.get_output_port(), builder, publish_period=H)
    measured_log = LogVectorOutput(encoder.get_output_port(), builder, publish_period=H)
    return builder.Build(), encoder, state_log, measured_log


def _Logged(diagram, state_log, measured_log, context):
    """(steps, states, measured) logged in `context`; the steps checked to be whole ones."""
    states = state_log.FindLog(context)
    measured = measured_log.FindLog(context).data().T
    steps = np.round(states.sample_times() / H)
    np.testing.assert_allclose(states.sample_times(), steps * H, rtol=1e-15, atol=0)
    return steps.astype(int), states.data().T, measured


NOISY = LoadRealism("noisy", time_step=H)


def test_the_encoder_gives_numpys_rounding_and_draws_at_every_step_of_a_long_run():
    # 12 blocks of draws (98 s at 2 ms): the encoder's table is reloaded 3 times on the way.
    config = _Realism(encoder_resolution=NOISY.encoder_resolution,
                      position_noise=NOISY.position_noise, velocity_noise=NOISY.velocity_noise,
                      seed=29)
    diagram, _, state_log, measured_log = _Build(config)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(12 * BLOCK * H)
    steps, states, measured = _Logged(diagram, state_log, measured_log, simulator.get_context())
    np.testing.assert_array_equal(steps, np.arange(12 * BLOCK + 1))
    # Rounding ties (q / r within a rounding of a half) may go either way: none is near here.
    fraction = np.abs(states[:, :6] / config.encoder_resolution % 1.0 - 0.5)
    assert fraction.min() > 1e-9
    np.testing.assert_array_equal(measured, _Expected(config, states, steps))
    # The positions are whole multiples of the step plus the noise: the noise is there.
    noise = measured - _Expected(_Realism(encoder_resolution=config.encoder_resolution),
                                 states, steps)
    assert np.std(noise[:, :6]) == pytest.approx(config.position_noise, rel=0.02)
    assert np.std(noise[:, 6:]) == pytest.approx(config.velocity_noise, rel=0.02)


@pytest.mark.parametrize("fields", [
    {"encoder_resolution": 2 * np.pi / 4096},
    {"position_noise": 3e-4},
    {"velocity_noise": 0.02, "seed": 4},
])
def test_an_encoder_of_one_effect_gives_numpys(fields):
    config = _Realism(**fields)
    diagram, _, state_log, measured_log = _Build(config)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(3000 * H)
    steps, states, measured = _Logged(diagram, state_log, measured_log, simulator.get_context())
    np.testing.assert_array_equal(measured, _Expected(config, states, steps))
    if "encoder_resolution" not in fields:
        assert not np.array_equal(measured, states)


def test_a_run_started_late_in_a_long_run_reads_the_draws_of_its_own_steps():
    # An hour at 2 ms and at 1 ms: the step times there are n h to the bit, the table's breaks
    # half a step off them.
    for time_step in (H, 1e-3):
        config = _Realism(position_noise=2e-4, velocity_noise=0.01, seed=3)
        builder = DiagramBuilder()
        encoder = builder.AddSystem(Encoder(config, time_step))
        builder.ExportInput(encoder.get_input_port(), "state")
        log = LogVectorOutput(encoder.get_output_port(), builder, publish_period=time_step)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        diagram.get_input_port().FixValue(context, np.zeros(12))
        first = int(3600.0 / time_step) - 700
        context.SetTime(first * time_step)
        simulator = Simulator(diagram, context)
        simulator.AdvanceTo((first + 1500) * time_step)
        samples = log.FindLog(context)
        steps = np.round(samples.sample_times() / time_step).astype(int)
        np.testing.assert_array_equal(steps, np.arange(first, first + 1501))
        sigma = np.repeat([2e-4, 0.01], 6)
        np.testing.assert_array_equal(samples.data().T, sigma * _Draws(3, first, 1501))


def test_chunks_a_second_run_and_the_same_seed_give_the_same_states():
    config = _Realism(encoder_resolution=NOISY.encoder_resolution, position_noise=2e-4,
                      velocity_noise=0.01, seed=8)
    end = 5 * BLOCK * H
    diagram, _, state_log, measured_log = _Build(config)
    whole = Simulator(diagram)
    whole.AdvanceTo(end)
    reference = _Logged(diagram, state_log, measured_log, whole.get_context())
    # The same diagram again from the start, after its table moved on (it is reloaded at
    # initialization), advanced in uneven chunks that end between steps.
    chunked = Simulator(diagram)
    for stop in np.arange(0.0013, end, 0.7771):
        chunked.AdvanceTo(stop)
    chunked.AdvanceTo(end)
    again = _Logged(diagram, state_log, measured_log, chunked.get_context())
    for a, b in zip(reference, again):
        np.testing.assert_array_equal(a, b)
    # A new encoder of the same seed: the same; of another seed: other noise.
    for seed, same in ((8, True), (9, False)):
        config.seed = seed
        other, _, state_log_2, measured_log_2 = _Build(config)
        simulator = Simulator(other)
        simulator.AdvanceTo(0.5)
        measured = _Logged(other, state_log_2, measured_log_2, simulator.get_context())[2]
        assert np.array_equal(measured, reference[2][:len(measured)]) == same


def test_a_time_a_few_roundings_off_a_step_reads_that_steps_draws():
    # As the Python encoder did (the step nearest the time): an event time computed another
    # way than n h may fall an ulp or two either side of it.
    config = _Realism(position_noise=2e-4, velocity_noise=0.01, seed=6)
    encoder = Encoder(config, H)
    context = encoder.CreateDefaultContext()
    encoder.get_input_port().FixValue(context, np.zeros(12))
    sigma = np.repeat([2e-4, 0.01], 6)
    draws = _Draws(6, 0, 4 * BLOCK)
    for step in (0, 1, 777, BLOCK - 1, BLOCK, 4 * BLOCK - 1):
        for nudge in (-2, -1, 0, 1, 2):
            time = step * H
            for _ in range(abs(nudge)):
                time = np.nextafter(time, np.inf if nudge > 0 else -np.inf)
            if time < 0.0:
                continue
            context.SetTime(time)
            np.testing.assert_array_equal(encoder.get_output_port().Eval(context),
                                          sigma * draws[step], err_msg=f"{step}, {nudge}")


def test_outside_its_table_the_encoder_reads_nan_not_another_steps_draws():
    # Only a context evaluated without the simulator's events, at a time far from the last
    # one simulated, can be there.
    config = _Realism(position_noise=2e-4, seed=1)
    encoder = Encoder(config, H)
    context = encoder.CreateDefaultContext()
    encoder.get_input_port().FixValue(context, np.zeros(12))
    np.testing.assert_array_equal(encoder.get_output_port().Eval(context),
                                  np.repeat([2e-4, 0.0], 6) * _Draws(1, 0, 1)[0])
    context.SetTime(100 * BLOCK * H)
    assert np.all(np.isnan(encoder.get_output_port().Eval(context)))


def test_the_stations_measured_state_is_numpys_encoder_of_the_plants():
    config = LoadRealism("noisy", time_step=H)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(
        StationConfig(interface="velocity"), plant_config=DefaultPlantConfig(H), realism=config))
    builder.ExportInput(station.GetInputPort("arm.velocity"), "velocity")
    true_log = LogVectorOutput(station.GetOutputPort("arm.state_true"), builder,
                               publish_period=H)
    measured_log = LogVectorOutput(station.GetOutputPort("arm.state_estimated"), builder,
                                   publish_period=H)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port().FixValue(context, np.array([0.8, -0.5, 0.6, 1.0, -0.7, 0.9]))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.6)  # the arm moving across many encoder steps, in 300 plant steps
    true = true_log.FindLog(context)
    steps = np.round(true.sample_times() / H).astype(int)
    expected = _Expected(config, true.data().T, steps)
    np.testing.assert_array_equal(measured_log.FindLog(context).data().T, expected)
    assert np.ptp(true.data()[0]) > 100 * config.encoder_resolution


def test_an_encoder_with_nothing_to_do_is_refused():
    with pytest.raises(ValueError, match="encoder_resolution or a noise"):
        Encoder(RealismConfig(), H)
