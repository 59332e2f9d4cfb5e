"""How real the simulated arm is: its servos, its command stream, its sensors, its model error.

A `RealismConfig` is part of every lab's scenario (`realism:`). Its default, the `ideal`
profile, is the station as it always was: computed-torque servos on the exact model, the
command read at every plant step, exact sensing. The other profiles shipped in
`models/realism/` change some of its fields:

- `course`: the course's Gazebo. Its ROS stack gave every joint a position interface with no
  PID gains, so Gazebo set each joint to its commanded position at every control step
  (300 Hz), and the labs' velocity commands reached it over a topic, integrated into those
  position commands. Here the velocity command is sampled at the stream's rate (with seeded
  timing jitter), held and read by the control loop at 300 Hz, integrated into the position
  reference, which the ideal servo follows exactly: at each control step the arm is where the
  position command puts it, as in Gazebo, without the servo dynamics Gazebo did not have.
- `servo`: joint servos as on hardware, a PID per joint acting on effort with gravity acting
  and no model feed-forward, with the gains the vendor's controller configuration lists;
  `servo_stiff` a stiffer set.
- `noisy`: `servo` with encoder quantisation, Gaussian noise on the measured q and v, a
  command delay of a few steps and a slower command stream.

Model error (a payload at the tool, the links' masses scaled) and joint friction are fields
any profile may set: the plant carries them, the servos keep the nominal model. Every profile
enforces the joints' effort limits from the arm's SDF (30 N m on joints 1 to 3, 10 on 4 to 6).

All randomness (jitter, noise) is drawn from `seed` by the step's index, so that the same seed
gives the same run, however the run is split into chunks.
"""

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import BsplineBasis
from pydrake.symbolic import Expression, MakeVectorVariable, Variable, if_then_else
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import (
    Adder,
    Gain,
    LinearSystem,
    Multiplexer,
    PassThrough,
    SymbolicVectorSystem,
    TrajectorySource,
    WrapToSystem,
)
from pydrake.trajectories import BsplineTrajectory

from anno_drake.arm.faults import CheckFaults, FaultConfig
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError

REALISM_DIR = Path(__file__).resolve().parents[2] / "models" / "realism"
SERVOS = ("computed_torque", "pid")
MAX_DELAY_STEPS = 1000
MAX_SEED = 2**63 - 1
# Draws are made in blocks of this many steps (or samples), each from its own counter-based
# generator keyed by the seed, so that any step's draw is found without drawing the ones before.
_BLOCK = 4096
# A regular stream's samples (`RegularStreamSteps`) are checked to fall on plant steps for
# this many samples: hours of simulated time at the shipped profiles' 100 Hz.
_ALIGNED_SAMPLES = 2**20


@dataclass
class PidGains:
    """A PID per joint on effort, as the vendor's ROS controllers define one.

    Attributes:
        kp: proportional gains (N m/rad), one per joint.
        ki: integral gains (N m/(rad s)).
        kd: derivative gains (N m s/rad), on the velocity error.
        integral_clamp: the bound on the integral term's effort (N m), as ROS's `i_clamp`.
    """

    kp: list[float] = field(default_factory=lambda: [100.0] * NUM_JOINTS)
    ki: list[float] = field(default_factory=lambda: [1.0] * NUM_JOINTS)
    kd: list[float] = field(default_factory=lambda: [1.0] * NUM_JOINTS)
    integral_clamp: list[float] = field(default_factory=lambda: [1.0] * NUM_JOINTS)

    def check(self, name: str = "pid") -> None:
        """Raises ScenarioError naming the first bad gain list."""
        for key, positive in (("kp", True), ("ki", False), ("kd", True),
                              ("integral_clamp", False)):
            values = np.asarray(getattr(self, key), dtype=float)
            kind = "positive" if positive else "non-negative"
            if values.shape != (NUM_JOINTS,):
                raise ScenarioError(
                    f"{name}.{key} must be {NUM_JOINTS} {kind} numbers (one per joint), got "
                    f"{len(values.reshape(-1))}")
            good = np.isfinite(values) & ((values > 0) if positive else (values >= 0))
            if not np.all(good):
                joint = int(np.argmin(good))
                raise ScenarioError(
                    f"{name}.{key}[{joint}] (joint {joint + 1}) must be a {kind} finite number, "
                    f"got {float(values[joint])!r}")


@dataclass
class RealismConfig:
    """How the station departs from the ideal arm (the defaults are the ideal profile).

    Attributes:
        profile: the profile's name, as the labs' results report it.
        servo: "computed_torque" (tau = M vd + C v - g on the nominal model, a PD term on the
            reference) or "pid" (a PID per joint on effort, gravity acting, no model).
        control_rate: the rate (Hz) at which the servos read the command (Gazebo's control
            loop); 0 reads it at every plant step.
        command_rate: the rate (Hz) at which the command stream delivers the lab's command,
            each sample held until the next; 0 delivers it at every plant step.
        command_jitter: each stream sample's arrival moves by up to this much (s) either way,
            uniformly at random; less than half the stream's period.
        command_delay_steps: the command reaches the servos this many plant steps late.
        pid: the `pid` servo's gains.
        encoder_resolution: the measured positions are rounded to multiples of this (rad);
            0 for exact ones.
        position_noise: the standard deviation (rad) of Gaussian noise on the measured q.
        velocity_noise: the standard deviation (rad/s) of Gaussian noise on the measured v.
        payload_mass: a mass (kg) fixed at the tool (the ee frame) that the servos do not know.
        mass_scale: the real links' masses and inertias are the nominal ones times this.
        viscous_friction: joint damping (N m s/rad), one per joint, unknown to the servos.
        coulomb_friction: dry friction (N m), one per joint, unknown to the servos: a torque
            of this size against the joint's motion, ramping up over `coulomb_velocity` (the
            ramp acts on the state at the start of the step, so the wrist's light joints take
            only a small dry friction or a wide ramp; a steeper one is refused).
        coulomb_velocity: the joint speed (rad/s) at which the dry friction reaches its full
            size (below it the friction grows linearly, so that a joint at rest is not kicked).
        seed: the seed of every random draw (jitter, noise).
        faults: faults injected into the run, each with its time (`anno_drake.arm.faults`:
            a push, a joint lock, an encoder freeze, a command dropout); none by default.
    """

    profile: str = "ideal"
    servo: str = "computed_torque"
    control_rate: float = 0.0
    command_rate: float = 0.0
    command_jitter: float = 0.0
    command_delay_steps: int = 0
    pid: PidGains = field(default_factory=PidGains)
    encoder_resolution: float = 0.0
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    payload_mass: float = 0.0
    mass_scale: float = 1.0
    viscous_friction: list[float] = field(default_factory=lambda: [0.0] * NUM_JOINTS)
    coulomb_friction: list[float] = field(default_factory=lambda: [0.0] * NUM_JOINTS)
    coulomb_velocity: float = 0.05
    seed: int = 0
    faults: list[FaultConfig] = field(default_factory=list)

    def check(self, time_step: float, name: str = "realism") -> None:
        """Raises ScenarioError (a ValueError) naming the first bad field, in one line.

        Args:
            time_step: the plant's step (s), against which the rates are checked.
            name: the config's name in the scenario, for the messages.
        """
        if not isinstance(self.profile, str) or not self.profile.strip():
            raise ScenarioError(f"{name}.profile must be a non-empty name, got {self.profile!r}")
        if self.servo not in SERVOS:
            listed = ", ".join(repr(servo) for servo in SERVOS)
            raise ScenarioError(f"{name}.servo must be one of {listed}, got {self.servo!r}")
        for key in ("control_rate", "command_rate"):
            rate = float(getattr(self, key))
            if not (np.isfinite(rate) and rate >= 0.0):
                raise ScenarioError(
                    f"{name}.{key} must be 0 (every plant step) or a positive rate in Hz, got "
                    f"{getattr(self, key)!r}")
            if rate > 0.0 and rate * time_step > 1.0 + 1e-9:
                raise ScenarioError(
                    f"{name}.{key} {rate:g} Hz is faster than the plant's step "
                    f"({1.0 / time_step:g} Hz); give 0 for every plant step")
        jitter = float(self.command_jitter)
        if not (np.isfinite(jitter) and jitter >= 0.0):
            raise ScenarioError(
                f"{name}.command_jitter must be a non-negative time in s, got "
                f"{self.command_jitter!r}")
        if jitter > 0.0:
            if self.command_rate == 0.0:
                raise ScenarioError(
                    f"{name}.command_jitter {jitter:g} s needs a command_rate (the stream "
                    "delivering at every plant step has no timing to jitter)")
            if jitter >= 0.5 / self.command_rate:
                raise ScenarioError(
                    f"{name}.command_jitter {jitter:g} s must be less than half the stream's "
                    f"period ({0.5 / self.command_rate:g} s), so that samples keep their order")
        delay = self.command_delay_steps
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or not (
                0 <= delay <= MAX_DELAY_STEPS):
            raise ScenarioError(
                f"{name}.command_delay_steps must be a whole number of plant steps in "
                f"[0, {MAX_DELAY_STEPS}], got {delay!r}")
        self.pid.check(f"{name}.pid")
        for key in ("viscous_friction", "coulomb_friction"):
            values = np.asarray(getattr(self, key), dtype=float)
            if values.shape != (NUM_JOINTS,) or not np.all(np.isfinite(values) & (values >= 0)):
                raise ScenarioError(
                    f"{name}.{key} must be {NUM_JOINTS} non-negative numbers (one per joint), "
                    f"got {getattr(self, key)!r}")
        for key in ("encoder_resolution", "position_noise", "velocity_noise", "payload_mass"):
            value = float(getattr(self, key))
            if not (np.isfinite(value) and value >= 0.0):
                raise ScenarioError(
                    f"{name}.{key} must be a non-negative finite number, got "
                    f"{getattr(self, key)!r}")
        for key in ("mass_scale", "coulomb_velocity"):
            value = float(getattr(self, key))
            if not (np.isfinite(value) and value > 0.0):
                raise ScenarioError(
                    f"{name}.{key} must be a positive finite number, got {getattr(self, key)!r}")
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
                0 <= seed <= MAX_SEED):
            raise ScenarioError(f"{name}.seed must be a whole number in [0, 2^63), got {seed!r}")
        CheckFaults(self.faults, f"{name}.faults")

    def has_command_stream(self) -> bool:
        """Whether the command passes through a stream (a rate, jitter or delay) at all."""
        return bool(self.control_rate or self.command_rate or self.command_delay_steps)

    def has_encoder(self) -> bool:
        """Whether the measured state differs from the plant's (quantised or noisy)."""
        return bool(self.encoder_resolution or self.position_noise or self.velocity_noise)

    def has_model_error(self) -> bool:
        """Whether the plant differs from the model the servos use."""
        return bool(self.payload_mass or self.mass_scale != 1.0 or any(self.viscous_friction)
                    or any(self.coulomb_friction))


def ProfileNames() -> list[str]:
    """The names of the profiles shipped in models/realism/, sorted."""
    return sorted(path.stem for path in REALISM_DIR.glob("*.yaml"))


def ProfilePath(name_or_file: str | Path) -> Path:
    """The YAML file of a profile given by name (a file of models/realism/) or by path.

    Raises:
        ScenarioError: a name that is no shipped profile and no file.
    """
    text = str(name_or_file)
    if text in ProfileNames():
        return REALISM_DIR / f"{text}.yaml"
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists() or "/" in text:
        return path
    raise ScenarioError(
        f"unknown realism profile {text!r}; the profiles are {', '.join(ProfileNames())} "
        "(or give a YAML file)")


def LoadRealism(name_or_file: str | Path | None = None, *,
                time_step: float = 1e-3) -> RealismConfig:
    """Loads and checks a realism profile (the ideal one with none).

    Args:
        name_or_file: a profile's name ("ideal", "course", "servo", ...) or a YAML file of
            RealismConfig fields.
        time_step: the plant's step (s) the profile is checked against.

    Raises:
        ScenarioError: in one line, naming the file's bad field.
    """
    if name_or_file is None:
        config = RealismConfig()
    else:
        config = LoadTypedYaml(RealismConfig, path=ProfilePath(name_or_file),
                               what="realism profile")
    config.check(time_step)
    return config


def _Uniform(seed: int, stream: int, block: int) -> np.ndarray:
    """Block `block` of uniform draws in [-1, 1) of one stream of the seed."""
    generator = np.random.Generator(np.random.Philox(key=[seed, stream], counter=block))
    return generator.uniform(-1.0, 1.0, _BLOCK)


def _Gaussian(seed: int, stream: int, block: int) -> np.ndarray:
    """Block `block` of standard normal draws, 2 NUM_JOINTS a step, of one stream of the seed."""
    generator = np.random.Generator(np.random.Philox(key=[seed, stream], counter=block))
    return generator.standard_normal((_BLOCK, 2 * NUM_JOINTS))


class _Draws:
    """Random draws of one stream by index, in blocks, the last block kept."""

    def __init__(self, draw, seed: int, stream: int):
        self._draw, self._seed, self._stream = draw, int(seed), stream
        self._block_index, self._block = -1, None

    def __getitem__(self, index: int):
        block, offset = divmod(int(index), _BLOCK)
        if block != self._block_index:
            self._block, self._block_index = self._draw(self._seed, self._stream, block), block
        return self._block[offset]


class CommandStream(LeafSystem):
    """The command as it reaches the servos: sampled by a stream, delayed, read by a loop.

    Input `command` (6), the lab's command at every plant step; output `command_delivered`
    (6), what the servos read. At every plant step h (step n at time n h):

    1. the stream (rate r, jitter J): sample k arrives at step round((k / r + J w_k) / h),
       w_k uniform in [-1, 1), and its value, the command at that step, is held until the
       next arrival (with r = 0 every step's command arrives);
    2. the delay: what arrived d steps before is passed on;
    3. the control loop (rate c): at its ticks (every 1 / c s, at the first step on or after
       the tick) it reads the delayed stream and holds the value until its next tick.

    State (discrete): the delivered command (6, its own group, which the output port reads
    without Python), and [held stream value (6); delay line (6 d); next sample's index; the
    step it arrives at; next tick's index].

    This is the reference: the station builds a regular stream (`RegularStreamSteps`) or a
    `ScheduledCommandStream`, which deliver what it delivers, to the bit, without Python at a
    plant step (tests/test_realism_stream.py).
    """

    def __init__(self, config: RealismConfig, time_step: float, initial_command):
        super().__init__()
        self._h = float(time_step)
        self._rate, self._jitter = float(config.command_rate), float(config.command_jitter)
        self._control_rate = float(config.control_rate)
        self._delay = int(config.command_delay_steps)
        self._jitters = _Draws(_Uniform, config.seed, 1)
        self._command_port = self.DeclareVectorInputPort("command", NUM_JOINTS)
        initial = np.asarray(initial_command, dtype=float)
        delivered, stream = self.InitialState(initial)
        self._delivered_index = self.DeclareDiscreteState(delivered)
        self._state_index = self.DeclareDiscreteState(stream)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self._h, offset_sec=0.0,
                                                update=self._Update)
        self.DeclareStateOutputPort("command_delivered", self._delivered_index)

    def InitialState(self, command) -> tuple[np.ndarray, np.ndarray]:
        """The state of a stream whose every stage holds `command` (6), at time 0: (delivered,
        the rest)."""
        command = np.asarray(command, dtype=float)
        first_arrival = float(self._Arrival(0)) if self._rate else 0.0
        return command.copy(), np.concatenate(
            [np.tile(command, self._delay + 1), [0.0, first_arrival, 0.0]])

    def SetCommand(self, context: Context, command) -> None:
        """Fills every stage of the stream with `command` (the arm at rest holding it)."""
        delivered, stream = self.InitialState(command)
        context.SetDiscreteState(self._delivered_index, delivered)
        context.SetDiscreteState(self._state_index, stream)

    def _Arrival(self, sample: int) -> int:
        """The step at which stream sample `sample` arrives."""
        time = sample / self._rate + (self._jitter * self._jitters[sample] if self._jitter
                                      else 0.0)
        return max(0, int(round(time / self._h)))

    def _Update(self, context: Context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._state_index).get_value()
        n, d = NUM_JOINTS, self._delay
        step = int(context.get_time() / self._h + 0.5)
        # Without a delay line nothing changes between an arrival and a tick: most steps.
        if not d and self._rate and self._control_rate and x[-2] > step and (
                x[-1] / self._control_rate > step * self._h * (1.0 + 1e-9)):
            return EventStatus.DidNothing()
        new = x.copy()
        # 1. The stream.
        if self._rate == 0.0:
            new[:n] = self._command_port.Eval(context)
        elif x[-2] <= step:
            new[:n] = self._command_port.Eval(context)
            sample = int(x[-3]) + 1
            arrival = self._Arrival(sample)
            while arrival <= step:
                sample += 1
                arrival = self._Arrival(sample)
            new[-3], new[-2] = sample, arrival
        # 2. The delay line, the last d stream values, oldest first: the oldest (the stream's
        # value d steps before this one) is passed on and leaves, the newest enters.
        if d:
            delayed = x[n:2 * n]
            new[n:n * d] = x[2 * n:n * (d + 1)]
            new[n * d:n * (d + 1)] = new[:n]
        else:
            delayed = new[:n]
        # 3. The control loop.
        if self._control_rate == 0.0:
            discrete_state.get_mutable_vector(self._delivered_index).SetFromVector(delayed)
        else:
            tick = int(x[-1])
            now = step * self._h * (1.0 + 1e-9)
            if tick / self._control_rate <= now:
                discrete_state.get_mutable_vector(self._delivered_index).SetFromVector(delayed)
                while tick / self._control_rate <= now:
                    tick += 1
                new[-1] = tick
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(new)
        return EventStatus.Succeeded()


def RegularStreamSteps(config: RealismConfig, time_step: float) -> tuple[int, int] | None:
    """A regular stream's shape in plant steps, (P, r); None when the stream is not regular.

    A stream is regular when it has no jitter and no control loop and, with a rate, its period
    is a whole number P of plant steps whose sample times k P h are the plant's step times
    (k P) h to the bit (so that a sample and the plant's step are one event). It then
    delivers what `CommandStream` does as a sample-and-hold every P steps (`StreamSample`;
    P = 0 for a stream without a rate) followed by a shift register of r commands at the
    plant's step: the sample taken at step n is read from step n + 1 on, as the stream's state
    is, and the register passes it on d steps later (r = d, the profile's delay); a stream
    without a rate takes the command at every step, its register then one longer (r = d + 1)
    in the sample's place. The station keeps the register in its servo reference, a discrete
    system at the plant's step already (`anno_drake.arm.station`): each discrete system
    updated at every step costs the simulator a pass over everything downstream of it, for
    the command the whole station.
    """
    if not config.has_command_stream() or config.command_jitter or config.control_rate:
        return None
    delay = int(config.command_delay_steps)
    if not config.command_rate:
        return 0, delay + 1
    steps = _AlignedSteps(float(config.command_rate), float(time_step))
    return None if steps is None else (steps, delay)


@functools.lru_cache(maxsize=32)
def _AlignedSteps(rate: float, time_step: float) -> int | None:
    """P when sample k of a stream at `rate` arrives at step k P, at time k (P h) equal to the
    plant's (k P) h, for the first _ALIGNED_SAMPLES samples; else None."""
    steps = round(1.0 / (rate * time_step))
    samples = np.arange(_ALIGNED_SAMPLES, dtype=float)
    if steps < 1 or not np.array_equal(np.round(samples / rate / time_step), samples * steps):
        return None
    if not np.array_equal(samples * (steps * time_step), (samples * steps) * time_step):
        return None
    return int(steps)


def StreamSample(sample_steps: int, time_step: float, initial_command) -> LinearSystem:
    """A regular stream's sample-and-hold (`RegularStreamSteps`): a discrete linear system at
    the stream's period, `sample_steps` plant steps, whose update copies its input `u` (6);
    output `y` (6) its state, which starts at `initial_command`."""
    n = NUM_JOINTS
    sample = LinearSystem(A=np.zeros((n, n)), B=np.eye(n), C=np.eye(n), D=np.zeros((n, n)),
                          time_period=sample_steps * float(time_step))
    sample.configure_default_state(np.asarray(initial_command, dtype=float))
    return sample


# A table of plant steps (the encoder's noise, a stream's schedule) is played this many draw
# blocks at a time (a few MB at most), moved along the run by one Python event per block.
_WINDOW_BLOCKS = 4


def _NoiseTable(seed: int, sigma: np.ndarray, first_block: int, blocks: int) -> np.ndarray:
    """sigma times the encoder's standard normal draws of steps first_block _BLOCK on, for
    `blocks` blocks: (blocks _BLOCK, 2 NUM_JOINTS), the same draws as step by step."""
    draws = [_Gaussian(seed, 2, block) for block in range(first_block, first_block + blocks)]
    return sigma * np.concatenate(draws)


def _HeldSamples(first_step: int, samples: np.ndarray, time_step: float) -> BsplineTrajectory:
    """A piecewise-constant trajectory whose value at the time of step first_step + i is
    samples[i] (each held from half a step before its step to half a step after, so that a
    time a rounding away from a step's still finds it), NaN for the step before and after."""
    guard = np.full((1, samples.shape[1]), np.nan)
    rows = np.concatenate([guard, samples, guard])
    steps = np.arange(first_step - 1, first_step + len(samples) + 2, dtype=float)
    # Order 1: the basis function of knot i is 1 on [knot i, knot i+1), so control point i
    # is the value between them.
    basis = BsplineBasis(1, (steps - 0.5) * time_step)
    return BsplineTrajectory(basis, list(rows[:, :, np.newaxis]))


class _TableWindow(LeafSystem):
    """Keeps a source loaded with the rows of a table of plant steps around the context's time.

    The table is `rows(first_block, blocks)`: the rows of steps first_block _BLOCK on, for
    `blocks` blocks, a pure function of its arguments (the seed's draws, a stream's schedule).
    The window's only work is an event at initialization and at the start of every block
    (_BLOCK steps: a power of two, so that each event's time is a plant step's to the bit):
    when the source's table does not hold this block and the next, it is reloaded with
    _WINDOW_BLOCKS blocks from this one. A reload changes no value the source already gave.
    Outside its table the source gives NaN. The table is the system's, not a context's: a
    context simulated by a `Simulator` finds its own rows (it is reloaded at `Initialize` for
    the context's time); one evaluated at a time far from the last one simulated, without the
    events, reads NaN.
    """

    def __init__(self, source: TrajectorySource, rows, time_step: float):
        super().__init__()
        self._source, self._rows = source, rows
        self._h = float(time_step)
        self._first_block = None
        self.Load(0)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Follow)
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            period_sec=_BLOCK * self._h, offset_sec=0.0, update=self._Follow)

    def Load(self, block: int) -> None:
        """Loads the source with _WINDOW_BLOCKS blocks of rows from `block` on."""
        table = self._rows(block, _WINDOW_BLOCKS)
        self._source.UpdateTrajectory(_HeldSamples(block * _BLOCK, table, self._h))
        self._first_block = block

    def _Follow(self, context: Context, state) -> EventStatus:
        block = max(0, int(round(context.get_time() / self._h))) // _BLOCK
        if not self._first_block <= block < self._first_block + _WINDOW_BLOCKS - 1:
            self.Load(block)
        return EventStatus.DidNothing()


def _ScheduleTable(rate: float, jitter: float, control_rate: float, seed: int,
                   time_step: float, first_block: int, blocks: int) -> np.ndarray:
    """A stream's schedule at the plant steps n from first_block _BLOCK on, for `blocks`
    blocks: (blocks _BLOCK, columns), with the same arithmetic as `CommandStream`'s.

    Its columns, a count each (whole numbers as floats): with a rate, the samples taken after
    step n, min {k : arrival(k) > n} (arrival as `CommandStream._Arrival`); with a control
    loop, the ticks read after step n, the number of k >= 0 with k / c <= n h (1 + 1e-9). A
    stream that has taken (read) fewer than these before step n takes (reads) at step n, as
    `CommandStream`'s `while` loops do.
    """
    h = float(time_step)
    steps = np.arange(first_block * _BLOCK, (first_block + blocks) * _BLOCK)
    columns = []
    if rate:
        # Samples before k0 arrive before the first step, and one before k1 after the last;
        # only those in between are drawn. A sample's draw is block k // _BLOCK's.
        spread = jitter + 3.0 / rate
        k0 = max(0, int(np.floor((steps[0] * h - spread) * rate)))
        k1 = int(np.ceil((steps[-1] * h + spread) * rate)) + 1
        first_draw = k0 // _BLOCK
        draws = np.concatenate([_Uniform(seed, 1, block)
                                for block in range(first_draw, (k1 - 1) // _BLOCK + 1)])
        samples = np.arange(k0, k1)
        times = samples / rate
        if jitter:
            times = times + jitter * draws[k0 - first_draw * _BLOCK:k1 - first_draw * _BLOCK]
        arrivals = np.maximum(0.0, np.round(times / h))
        # The first sample arriving after n is the first whose running largest arrival is
        # after n (arrivals are in order unless the jitter is within a rounding of half the
        # period; CommandStream's loop stops at the first such sample either way).
        latest = np.maximum.accumulate(arrivals)
        if not latest[-1] > steps[-1]:
            raise AssertionError("the schedule's samples end before its last step")
        columns.append(k0 + np.searchsorted(latest, steps, side="right"))
    if control_rate:
        now = steps * h * (1.0 + 1e-9)
        ticks = np.floor(now * control_rate) + 1.0
        # Made exact against CommandStream's test, tick / c <= now, whatever the rounding.
        while np.any(below := ticks / control_rate <= now):
            ticks += below
        while np.any(above := (ticks - 1.0) / control_rate > now):
            ticks -= above
        columns.append(ticks)
    return np.stack(columns, axis=1).astype(float)


def _AsExpression(value) -> Expression:
    """A symbolic Expression of a Variable, a number or an Expression."""
    return value if isinstance(value, Expression) else Expression(value)


class ScheduledCommandStream(Diagram):
    """`CommandStream` for every stream that is not regular (jitter, a control loop, a period
    of no whole number of plant steps), of Drake's C++ systems: no Python at a plant step.

    What `CommandStream` decides at step n depends on the step and the seed, never on the
    command: whether the stream takes the command (a sample has arrived since it last took
    one) and whether the loop reads (a tick has come since its last). Both are counts,
    precomputed in blocks (`_ScheduleTable`) and played by a `TrajectorySource` that
    `_TableWindow` reloads once a block. A `SymbolicVectorSystem` at the plant's step holds
    `CommandStream`'s state, [held stream value (6); delay line (6 d), oldest first; delivered
    (6); samples taken; ticks read], and updates it as `CommandStream._Update` does: a sample
    is taken when the schedule's count exceeds the taken one (an `if_then_else`, which picks
    the command or the held value to the bit, the sign of a zero and an infinity included),
    the delay line passes on its oldest and takes the new stream value, and a tick reads the
    oldest (the new stream value without a delay line); the counts then become the
    schedule's. A stream whose state is `SetCommand`'s at any time therefore does at its
    first step what `CommandStream` does there (it takes and reads what is due), and a
    run started far into the schedule finds its own rows (`_TableWindow`).

    Input `command` (6), output `command_delivered` (6). A command with a NaN in it, which
    `CommandStream` would hold or pass on, stops the simulation with Drake's error ("NaN is
    detected in the initialization of an environment"), as does a schedule read outside its
    table (see `_TableWindow`). Its cost grows with the delay line (a variable per joint and
    step of delay).
    """

    def __init__(self, config: RealismConfig, time_step: float, initial_command):
        super().__init__()
        rate, control_rate = float(config.command_rate), float(config.control_rate)
        if not (rate or control_rate):
            raise ValueError(
                "ScheduledCommandStream needs a command_rate or a control_rate (a stream that "
                "only delays is a regular one, RegularStreamSteps)")
        h, n, delay = float(time_step), NUM_JOINTS, int(config.command_delay_steps)
        self._delay = delay
        initial = np.asarray(initial_command, dtype=float)
        builder = DiagramBuilder()
        schedule = builder.AddNamedSystem("schedule", TrajectorySource(
            _HeldSamples(0, np.zeros((1, bool(rate) + bool(control_rate))), h)))
        builder.AddNamedSystem("schedule_window", _TableWindow(schedule, functools.partial(
            _ScheduleTable, rate, float(config.command_jitter), control_rate,
            int(config.seed), h), h))
        command = MakeVectorVariable(n, "command")
        due = [Variable("samples_due")] if rate else []
        due += [Variable("ticks_due")] if control_rate else []
        held = MakeVectorVariable(n, "held")
        line = MakeVectorVariable(n * delay, "line") if delay else np.array([], dtype=object)
        delivered = MakeVectorVariable(n, "delivered")
        counts = [Variable("samples_taken")] if rate else []
        counts += [Variable("ticks_read")] if control_rate else []
        # Drake's discrete state starts at zero: until the first update (or SetCommand), a
        # stream of another initial command reads that command in place of its stages.
        primed = [Variable("primed")] if np.any(initial != 0.0) else []

        def Stage(values):
            if not primed:
                return list(values)
            return [if_then_else(primed[0] > 0.5, value, initial[i % n])
                    for i, value in enumerate(values)]

        held_now, line_now, delivered_now = Stage(held), Stage(line), Stage(delivered)
        if rate:
            new_held = [if_then_else(due[0] > counts[0], command[i], held_now[i])
                        for i in range(n)]
        else:
            new_held = list(command)
        if delay:
            passed_on = line_now[:n]
            new_line = line_now[n:] + new_held
        else:
            passed_on, new_line = new_held, []
        if control_rate:
            new_delivered = [if_then_else(due[-1] > counts[-1], passed_on[i], delivered_now[i])
                             for i in range(n)]
        else:
            new_delivered = list(passed_on)
        dynamics = (new_held + new_line + new_delivered + list(due) + [1.0] * len(primed))
        state = np.concatenate([held, line, delivered, np.array(counts + primed, dtype=object)])
        self._primed = bool(primed)
        self._stream = builder.AddNamedSystem("stream", SymbolicVectorSystem(
            state=state, input=np.concatenate([command, np.array(due, dtype=object)]),
            dynamics=np.array([_AsExpression(value) for value in dynamics]),
            output=np.array([_AsExpression(value) for value in delivered_now]), time_period=h))
        inputs = builder.AddNamedSystem("stream_inputs", Multiplexer([n, len(due)]))
        builder.ExportInput(inputs.get_input_port(0), "command")
        builder.Connect(schedule.get_output_port(), inputs.get_input_port(1))
        builder.Connect(inputs.get_output_port(), self._stream.get_input_port())
        builder.ExportOutput(self._stream.get_output_port(), "command_delivered")
        builder.BuildInto(self)

    def SetCommand(self, context: Context, command) -> None:
        """Fills every stage of the stream with `command` (the arm at rest holding it), nothing
        taken or read yet, as `CommandStream.SetCommand` does."""
        command = np.asarray(command, dtype=float)
        stream_context = self.GetMutableSubsystemContext(self._stream, context)
        state = stream_context.get_mutable_discrete_state_vector()
        stages = np.tile(command, self._delay + 2)
        values = np.zeros(state.size())
        values[:len(stages)] = stages
        if self._primed:
            values[-1] = 1.0
        state.SetFromVector(values)


def AddEncoder(builder: DiagramBuilder, config: RealismConfig, time_step: float,
               state: OutputPort) -> OutputPort:
    """Adds the profile's encoder to `builder`, reading the output port `state` ([q; v], 12);
    returns the port of the measured state (12).

    The measured state is q rounded to the encoder's resolution and Gaussian noise on q and v,
    drawn for each plant step from the seed, of Drake's C++ systems, so that no Python runs at
    a plant step. The rounding: -q wrapped into [-r/2, r/2) (`WrapToSystem`, r the resolution)
    is -q minus the product r (-k), k the whole number nearest q / r, and that difference is
    exact (two numbers within r/2 of each other), so q plus it is the product r k as numpy
    rounds it. The noise, sigma times the standard normal draws of the step (blocks of
    `_BLOCK` steps, each from its own Philox generator of the seed), is played by a
    `TrajectorySource` of a piecewise-constant trajectory (`_TableWindow`). The sum is
    [q; v] + [-q + k r; 0] + noise, added in that order. It equals numpy's round(q / r) r plus
    the noise to the bit (tests/test_encoder.py), but where q / r is within a rounding of a
    half (a tie rounds down here, to even in numpy) and for the sign of a zero (a position
    rounded to 0, a velocity of 0) without noise on it.

    The systems go into `builder` itself (named "encoder_..." and "encoder", the sum), not
    into a diagram of their own: a nested diagram costs the simulator about as much at every
    step as one of its systems.

    Raises:
        ValueError: when the profile has neither a resolution nor noise.
    """
    n = NUM_JOINTS
    resolution = float(config.encoder_resolution)
    sigma = np.concatenate([np.full(n, float(config.position_noise)),
                            np.full(n, float(config.velocity_noise))])
    if not (resolution or np.any(sigma)):
        raise ValueError("Encoder needs an encoder_resolution or a noise (the profile has "
                         "neither: its measured state is the plant's)")
    terms = []  # output ports, added in this order after the state
    if resolution:
        # [-q; 0], then -q wrapped: [-q + k r; 0].
        negate = builder.AddNamedSystem("encoder_negate_q", Gain(
            np.concatenate([np.full(n, -1.0), np.zeros(n)])))
        wrap = builder.AddNamedSystem("encoder_wrap_q", WrapToSystem(2 * n))
        for joint in range(n):
            wrap.set_interval(joint, -0.5 * resolution, 0.5 * resolution)
        builder.Connect(state, negate.get_input_port())
        builder.Connect(negate.get_output_port(), wrap.get_input_port())
        terms.append(wrap.get_output_port())
    if np.any(sigma):
        source = builder.AddNamedSystem("encoder_noise", TrajectorySource(
            _HeldSamples(0, np.zeros((1, 2 * n)), time_step)))
        builder.AddNamedSystem("encoder_noise_window", _TableWindow(
            source, functools.partial(_NoiseTable, int(config.seed), sigma), time_step))
        terms.append(source.get_output_port())
    add = builder.AddNamedSystem("encoder", Adder(1 + len(terms), 2 * n))
    builder.Connect(state, add.get_input_port(0))
    for index, term in enumerate(terms):
        builder.Connect(term, add.get_input_port(1 + index))
    return add.get_output_port()


class Encoder(Diagram):
    """`AddEncoder`'s systems as a diagram of their own, for an encoder on any state: input
    `state` (12, [q; v]), output `state_measured` (12). (The station adds the systems to its
    own builder instead.)"""

    def __init__(self, config: RealismConfig, time_step: float):
        super().__init__()
        builder = DiagramBuilder()
        state = builder.AddNamedSystem("state", PassThrough(2 * NUM_JOINTS))
        builder.ExportInput(state.get_input_port(), "state")
        measured = AddEncoder(builder, config, time_step, state.get_output_port())
        builder.ExportOutput(measured, "state_measured")
        builder.BuildInto(self)


def RealismResults(scenario) -> dict:
    """What a lab's results say of its realism: {"realism": profile name, "seed": seed}.

    Args:
        scenario: the lab's scenario (a `LabScenario`, or anything with a `realism` field), or
            None for the default (ideal, seed 0).
    """
    realism = getattr(scenario, "realism", None) or RealismConfig()
    return {"realism": realism.profile, "seed": int(realism.seed)}
