"""The Anno arm in a Drake diagram: plant, SceneGraph and the servo interfaces.

`MakeArmStation` returns a diagram in the manner of a hardware station: a discrete
MultibodyPlant (1 ms, SAP) whose joints are driven by computed-torque servos (Drake's
`InverseDynamics` on the same plant: tau = M(q) vd + C(q, v) v - g(q), the acceleration vd from
the reference and a PD term), behind one of two command interfaces like the course's ROS
controllers:

- "velocity": input `arm.velocity` (6 joint velocities), clipped to the velocity limit, its
  change per step limited (an acceleration limit a jumping command meets, a smooth one never)
  and integrated into a position reference; a constant command gives a constant joint speed
  and a zero command holds still without drift.
- "position": input `arm.position` (6 joint positions). The reference approaches the command
  at no more than the velocity limit (a first-order slew, clipped, its acceleration limited at
  the start of a move), through the same integrator, and settles on it exactly.

Outputs (both interfaces): `arm.state` [q; v], `arm.position_measured`, `arm.velocity_measured`,
`arm.ee_pose_measured` (the ee pose read from the plant, `[x, y, z, roll, pitch, yaw]`),
`arm.position_commanded` and `arm.velocity_commanded` (the servo reference, after clipping),
`arm.desired_state` (the state the arm should be in now: the reference position and the
velocity commanded over the last step), `body_poses` and `query_object`.

Why computed torque rather than the plant's own PD servos: with the plant's PD gains SAP
solves a constrained problem at every step (about 4 times the cost of the step itself here),
while the same tracking comes from torques computed outside the plant, and the plant's step
stays unconstrained and cheap. The PD term runs on the state at the start of the step, so its
gains are kept well inside the discrete stability limit (omega h = 0.15 at 1 ms).
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, SceneGraph
from pydrake.multibody.parsing import (
    LoadModelDirectives,
    Parser,
    ProcessModelDirectives,
)
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    AffineSystem,
    Demultiplexer,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    Saturation,
)

from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT, NUM_JOINTS
from anno_drake.arm.sensors import EePoseSensor

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
ARM_URL = "package://anno_drake/anno.sdf"
LAB5_SCENE_URL = "package://anno_drake/lab5_scene.dmd.yaml"
ARM_MODEL_NAME = "anno"
EE_FRAME_NAME = "ee"
BASE_FRAME_NAME = "base"

INTERFACES = ("position", "velocity")
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")

# The servos' closed loop per joint, in acceleration units (the computed torque decouples the
# joints): natural frequency (rad/s) and damping ratio. The PD term is explicit (it acts on the
# state at the start of each step), so omega h must stay well below 1 (0.15 at 1 ms, 0.3 at 2).
DEFAULT_SERVO_FREQUENCY = 150.0
DEFAULT_DAMPING_RATIO = 1.0
DEFAULT_POSITION_SLEW_RATE = 20.0
# The velocity interface's limit on the command's change (rad/s^2), the same acceleration as
# the position interface's at the start of a move (20/s times 3 rad/s): well within what the
# joints' effort limits deliver, so the arm stays on its reference and within its velocity
# limit whatever it is commanded (a few times more already saturates them in some poses).
DEFAULT_COMMAND_ACCELERATION_LIMIT = 60.0


def AddAnnoPackage(parser: Parser) -> None:
    """Makes `package://anno_drake/...` resolve to this project's models folder."""
    package_xml = MODELS_DIR / "package.xml"
    if not package_xml.exists():
        raise FileNotFoundError(
            f"cannot find the anno_drake models at {MODELS_DIR}: install the project in "
            "editable mode (pip install -e .) from its source tree"
        )
    if not parser.package_map().Contains("anno_drake"):
        parser.package_map().AddPackageXml(str(package_xml))


def AddAnnoArm(plant: MultibodyPlant, parser: Parser | None = None):
    """Adds the arm to a plant, its base welded to the world origin.

    Returns:
        The arm's model instance.
    """
    parser = parser or Parser(plant)
    AddAnnoPackage(parser)
    (model,) = parser.AddModels(url=ARM_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_FRAME_NAME, model))
    return model


def MakeArmControlPlant() -> MultibodyPlant:
    """A finalized, continuous plant of the arm alone, for controllers' own kinematics."""
    plant = MultibodyPlant(time_step=0.0)
    AddAnnoArm(plant)
    plant.Finalize()
    return plant


@dataclass
class StationConfig:
    """How the simulated arm is built.

    Attributes:
        interface: "position" or "velocity" (see the module docstring).
        time_step: the plant's discrete step (s).
        contact_approximation: "sap", "lagged" or "similar" (the discrete solver; the arm
            alone makes no contact, so they agree).
        scene_directives: a `package://` or file URL of model directives to add (e.g. the lab-5
            scene), or None for the arm alone.
        velocity_limit: per-joint clip of the velocity interface (rad/s).
        servo_frequency: the servo loop's natural frequency (rad/s), the same for every joint.
        damping_ratio: the servo loop's damping ratio.
        position_slew_rate: gain (1/s) with which the position interface's reference
            approaches the command, its speed clipped to velocity_limit.
        acceleration_feedforward: include the reference's acceleration in vd (else the
            servos are PD with gravity and Coriolis compensation only, and lag their reference).
        command_acceleration_limit: the velocity interface's limit on the change of its
            command (rad/s^2): a command that jumps further in one step (a reversal asks for
            thousands) would ask the joints for more torque than they have, and the arm,
            falling behind its reference, would exceed the velocity limit catching up.
    """

    interface: str = "position"
    time_step: float = 1e-3
    contact_approximation: str = "sap"
    scene_directives: str | None = None
    velocity_limit: list[float] = field(
        default_factory=lambda: HARDWARE_VELOCITY_LIMIT.tolist()
    )
    servo_frequency: float = DEFAULT_SERVO_FREQUENCY
    damping_ratio: float = DEFAULT_DAMPING_RATIO
    position_slew_rate: float = DEFAULT_POSITION_SLEW_RATE
    acceleration_feedforward: bool = True
    command_acceleration_limit: float = DEFAULT_COMMAND_ACCELERATION_LIMIT

    def check(self) -> None:
        """Raises ValueError naming the first bad field."""
        if self.interface not in INTERFACES:
            raise ValueError(f"interface must be one of {INTERFACES}, got {self.interface!r}")
        if self.contact_approximation not in CONTACT_APPROXIMATIONS:
            raise ValueError(
                f"contact_approximation must be one of {CONTACT_APPROXIMATIONS}, "
                f"got {self.contact_approximation!r}"
            )
        if not (np.isfinite(self.time_step) and self.time_step > 0):
            raise ValueError(f"time_step must be positive, got {self.time_step!r}")
        values = np.asarray(self.velocity_limit, dtype=float)
        if values.shape != (NUM_JOINTS,) or not np.all(np.isfinite(values) & (values > 0)):
            raise ValueError(f"velocity_limit must be {NUM_JOINTS} positive numbers, got {values}")
        for name in ("servo_frequency", "damping_ratio", "position_slew_rate",
                     "command_acceleration_limit"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        # The explicit PD loop on the plant's semi-implicit Euler step is stable for h kd < 2
        # and h^2 kp < 4 - 2 h kd; keep well inside: h kd <= 1 and h^2 kp <= 0.25.
        h, omega = self.time_step, self.servo_frequency
        if h * 2.0 * self.damping_ratio * omega > 1.0 or (h * omega) ** 2 > 0.25:
            raise ValueError(
                f"servo_frequency {omega!r} rad/s with damping_ratio {self.damping_ratio!r} is "
                f"too stiff for time_step {h!r} s: the explicit servo needs "
                "2 zeta omega h <= 1 and (omega h)^2 <= 0.25"
            )


def MakeArmStation(
    config: StationConfig | None = None,
    *,
    add_scene: Callable[[MultibodyPlant, Parser], None] | None = None,
    meshcat=None,
) -> Diagram:
    """Builds the simulated arm as a diagram with ports named `arm.<signal>`.

    Args:
        config: how to build it; default: position interface, 1 ms, SAP, arm alone.
        add_scene: optional callback adding more models or geometry to the plant before it is
            finalized (the lab-5 scenario uses it).
        meshcat: if given, a MeshcatVisualizer of the illustration geometry is added inside.

    Returns:
        The diagram, named "station"; its subsystems "plant" and "scene_graph" are reachable
        with `GetSubsystemByName`.
    """
    config = config or StationConfig()
    config.check()
    builder = DiagramBuilder()
    # Unsampled output ports: with sampled ones (Drake's default) the state the controllers
    # read during a step is the one sampled at the previous step, a one-step delay that a
    # position feedback loop turns into a lag of a full step behind its plan.
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step,
        discrete_contact_approximation=config.contact_approximation,
        use_sampled_output_ports=False,
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    parser = Parser(plant)
    arm = AddAnnoArm(plant, parser)
    if config.scene_directives is not None:
        directives = LoadModelDirectives(_resolve(parser, config.scene_directives))
        ProcessModelDirectives(directives, plant, parser)
    if add_scene is not None:
        add_scene(plant, parser)

    plant.Finalize()
    ApplyArmCollisionFilters(plant, scene_graph)
    if plant.num_positions() != NUM_JOINTS or plant.num_velocities() != NUM_JOINTS:
        raise ValueError(
            "the scene must not add degrees of freedom to the station's plant, got "
            f"{plant.num_positions()} positions"
        )

    # The servos: tau = M(q) vd + C(q, v) v - g(q) from the measured state, by Drake's
    # InverseDynamics on this plant (owned by the diagram, so it lives as long as the system
    # does; the scene is welded, so the arm has all the dofs).
    servo = builder.AddNamedSystem(
        "servo", InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kInverseDynamics)
    )
    builder.Connect(plant.get_state_output_port(arm), servo.get_input_port_estimated_state())
    builder.Connect(servo.get_output_port_generalized_force(),
                    plant.get_actuation_input_port(arm))
    limit = np.asarray(config.velocity_limit, dtype=float)
    clip = builder.AddNamedSystem("velocity_clip", Saturation(-limit, limit))
    reference, acceleration = _ServoReference(config)
    reference = builder.AddNamedSystem("servo_reference", reference)
    desired_state = reference.get_output_port()
    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    if config.interface == "velocity":
        builder.ExportInput(clip.get_input_port(), "arm.velocity")
        command = _AddCommandRateLimit(builder, config, clip.get_output_port(), desired_state)
    else:
        command = _AddPositionSlew(builder, config, clip, desired_state)
    builder.Connect(command, reference.get_input_port())
    acceleration = builder.AddNamedSystem("servo_acceleration", acceleration)
    acceleration_input = builder.AddNamedSystem(
        "servo_acceleration_input", Multiplexer([NUM_JOINTS, 2 * NUM_JOINTS, 2 * NUM_JOINTS])
    )
    builder.Connect(command, acceleration_input.get_input_port(0))
    builder.Connect(desired_state, acceleration_input.get_input_port(1))
    builder.Connect(plant.get_state_output_port(arm), acceleration_input.get_input_port(2))
    builder.Connect(acceleration_input.get_output_port(), acceleration.get_input_port())
    builder.Connect(acceleration.get_output_port(), servo.get_input_port_desired_acceleration())
    builder.ExportOutput(desired_state, "arm.desired_state")
    position_reference = builder.AddNamedSystem(
        "position_reference", MatrixGain(np.hstack([identity, zeros]))
    )
    builder.Connect(desired_state, position_reference.get_input_port())
    builder.ExportOutput(position_reference.get_output_port(), "arm.position_commanded")
    builder.ExportOutput(command, "arm.velocity_commanded")

    demux = builder.AddNamedSystem("state_demux", Demultiplexer([NUM_JOINTS, NUM_JOINTS]))
    builder.Connect(plant.get_state_output_port(arm), demux.get_input_port())
    builder.ExportOutput(plant.get_state_output_port(arm), "arm.state")
    builder.ExportOutput(demux.get_output_port(0), "arm.position_measured")
    builder.ExportOutput(demux.get_output_port(1), "arm.velocity_measured")

    sensor = builder.AddNamedSystem(
        "ee_pose_sensor", EePoseSensor(plant, plant.GetFrameByName(EE_FRAME_NAME, arm))
    )
    builder.Connect(scene_graph.get_query_output_port(), sensor.get_input_port())
    builder.ExportOutput(sensor.get_output_port(), "arm.ee_pose_measured")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role

        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram


def _AddPositionSlew(builder: DiagramBuilder, config: StationConfig, clip: Saturation,
                     desired_state):
    """The position interface: exports `arm.position` and returns the velocity command port.

    The reference's speed is k (q_command - q_reference), clipped to the velocity limit (a step
    fed straight to the servos would swing the arm at tens of rad/s), and its change per step
    is clipped to k v_max h: an acceleration limit the slew's own exponential approach never
    reaches, so it only shapes the start of a move (the servos' torque then stays within the
    joints' effort limits, and the arm does not overshoot the speed limit catching up).
    """
    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    k, h = config.position_slew_rate, config.time_step
    limit = np.asarray(config.velocity_limit, dtype=float)
    error_mux = builder.AddNamedSystem(
        "position_error_mux", Multiplexer([NUM_JOINTS, 2 * NUM_JOINTS])
    )
    builder.ExportInput(error_mux.get_input_port(0), "arm.position")
    builder.Connect(desired_state, error_mux.get_input_port(1))
    slew = builder.AddNamedSystem(
        "position_slew", MatrixGain(k * np.hstack([identity, -identity, zeros]))
    )
    builder.Connect(error_mux.get_output_port(), slew.get_input_port())
    builder.Connect(slew.get_output_port(), clip.get_input_port())
    # command = u_prev + clip(speed - u_prev, +-k v_max h)
    change_mux = builder.AddNamedSystem(
        "position_change_mux", Multiplexer([NUM_JOINTS, 2 * NUM_JOINTS])
    )
    builder.Connect(clip.get_output_port(), change_mux.get_input_port(0))
    builder.Connect(desired_state, change_mux.get_input_port(1))
    change = builder.AddNamedSystem(
        "position_change", MatrixGain(np.hstack([identity, zeros, -identity]))
    )
    builder.Connect(change_mux.get_output_port(), change.get_input_port())
    change_limit = k * limit * h
    change_clip = builder.AddNamedSystem(
        "position_change_clip", Saturation(-change_limit, change_limit)
    )
    builder.Connect(change.get_output_port(), change_clip.get_input_port())
    previous = builder.AddNamedSystem("previous_command", MatrixGain(np.hstack([zeros, identity])))
    builder.Connect(desired_state, previous.get_input_port())
    command = builder.AddNamedSystem("position_command", Adder(2, NUM_JOINTS))
    builder.Connect(change_clip.get_output_port(), command.get_input_port(0))
    builder.Connect(previous.get_output_port(), command.get_input_port(1))
    return command.get_output_port()


def _StatelessAffine(D: np.ndarray, y0: np.ndarray) -> AffineSystem:
    """y = D u + y0, without state (an AffineSystem of size 0)."""
    return AffineSystem(A=np.zeros((0, 0)), B=np.zeros((0, D.shape[1])), f0=np.zeros(0),
                        C=np.zeros((D.shape[0], 0)), D=D, y0=y0)


def _AddExactClip(builder: DiagramBuilder, name: str, value, bounds_input, D: np.ndarray,
                  y0: np.ndarray):
    """value + min(r, 0) + max(s, 0) with [r; s] = D bounds_input + y0: `value` kept within
    [value + s, value + r], and passed on to the bit (exact zeros added) when r >= 0 >= s."""
    slack = builder.AddNamedSystem(f"{name}_slack", _StatelessAffine(D, y0))
    builder.Connect(bounds_input, slack.get_input_port())
    inf, zeros = np.full(NUM_JOINTS, np.inf), np.zeros(NUM_JOINTS)
    excess = builder.AddNamedSystem(f"{name}_excess", Saturation(
        np.concatenate([-inf, zeros]), np.concatenate([zeros, inf])))
    builder.Connect(slack.get_output_port(), excess.get_input_port())
    split = builder.AddNamedSystem(f"{name}_split", Demultiplexer([NUM_JOINTS, NUM_JOINTS]))
    builder.Connect(excess.get_output_port(), split.get_input_port())
    limited = builder.AddNamedSystem(name, Adder(3, NUM_JOINTS))
    builder.Connect(value, limited.get_input_port(0))
    builder.Connect(split.get_output_port(0), limited.get_input_port(1))
    builder.Connect(split.get_output_port(1), limited.get_input_port(2))
    return limited.get_output_port()


def _AddCommandRateLimit(builder: DiagramBuilder, config: StationConfig, command,
                         desired_state):
    """The velocity interface's command, its change per step limited to a_max h; returns
    the limited command's port.

    A command that jumps asks the servos for the jump over one step: a reversal from -3 to
    3 rad/s is 6000 rad/s^2, the joints' effort limits cut the torque, the arm falls behind
    its reference and would overshoot the velocity limit catching up (and the reaction
    torques throw the light wrist joints about). A command that changes by less than a_max h
    a step passes unchanged, to the bit.
    """
    h = config.time_step
    change = np.full(NUM_JOINTS, float(config.command_acceleration_limit) * h)
    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    inputs = builder.AddNamedSystem("command_rate_mux", Multiplexer([NUM_JOINTS, 2 * NUM_JOINTS]))
    builder.Connect(command, inputs.get_input_port(0))
    builder.Connect(desired_state, inputs.get_input_port(1))
    # r = u_prev + a h - u >= 0 and s = u_prev - a h - u <= 0 while the change is within a h.
    D = np.vstack([np.hstack([-identity, zeros, identity]),
                   np.hstack([-identity, zeros, identity])])
    return _AddExactClip(builder, "command_rate_limit", command, inputs.get_output_port(), D,
                         np.concatenate([change, -change]))


def _ServoReference(config: StationConfig) -> tuple[LinearSystem, MatrixGain]:
    """The servos' reference and desired acceleration: (reference, acceleration).

    `reference`, a discrete linear system with state and output [q_ref; u_prev], the reference
    position and the velocity command of the last step, updated with the plant's step h as
    q_ref[n+1] = q_ref[n] + h u[n], u_prev[n+1] = u[n] (the command is held over each step, so
    the integration is exact); input u, the clipped command.

    `acceleration`, a gain from [u; q_ref; u_prev; q; v] (with the measured state) to

        vd = (u - u_prev) / h + kp (q_ref - q) + kd (u_prev - v).

    The plant's step is semi-implicit Euler, v[n+1] = v[n] + h vd, q[n+1] = q[n] + h v[n+1],
    and the computed torque gives it exactly vd; so an arm on its reference (q = q_ref,
    v = u_prev) stays on it to rounding, and any error decays as the PD loop's
    (kp = omega^2, kd = 2 zeta omega). Without acceleration feed-forward the first term is left
    out. (Two systems, not one: the reference has no feedthrough, which the position
    interface's slew needs.)
    """
    h = config.time_step
    omega, zeta = config.servo_frequency, config.damping_ratio
    kp, kd = omega**2, 2.0 * zeta * omega
    feedforward = 1.0 / h if config.acceleration_feedforward else 0.0
    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    reference = LinearSystem(
        A=np.block([[identity, zeros], [zeros, zeros]]),
        B=np.vstack([h * identity, identity]),
        C=np.eye(2 * NUM_JOINTS),
        D=np.zeros((2 * NUM_JOINTS, NUM_JOINTS)),
        time_period=h,
    )
    acceleration = MatrixGain(np.hstack([
        feedforward * identity, kp * identity, (kd - feedforward) * identity,
        -kp * identity, -kd * identity,
    ]))
    return reference, acceleration


def _resolve(parser: Parser, url: str) -> str:
    if url.startswith("package://"):
        return parser.package_map().ResolveUrl(url)
    if url.startswith("file://"):
        return url[len("file://"):]
    return url


def ApplyArmCollisionFilters(plant: MultibodyPlant, scene_graph: SceneGraph) -> None:
    """Skips the collision pairs the task never needs.

    The servos and joint limits keep the arm from folding into itself, so arm-vs-arm pairs are
    excluded; the base and the shoulder column stand on the table, so they are excluded against
    a model named "table" (links 2 to 6 still count against it).
    """
    arm = plant.GetModelInstanceByName(ARM_MODEL_NAME)
    geometries = GeometrySet()
    for body_index in plant.GetBodyIndices(arm):
        geometries.Add(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
    manager = scene_graph.collision_filter_manager()
    manager.Apply(CollisionFilterDeclaration().ExcludeWithin(geometries))
    if plant.HasModelInstanceNamed("table"):
        table = plant.GetModelInstanceByName("table")
        table_geometries = GeometrySet()
        for body_index in plant.GetBodyIndices(table):
            table_geometries.Add(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
        standing = GeometrySet()
        for name in (BASE_FRAME_NAME, "link1"):
            standing.Add(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, arm)))
        manager.Apply(CollisionFilterDeclaration().ExcludeBetween(standing, table_geometries))


def SetArmPositions(station: Diagram, station_context: Context, q) -> None:
    """Puts the arm at rest at q, with the servo reference (if integrated) at q too.

    Args:
        station: a diagram from `MakeArmStation`.
        station_context: the station's context (or its subsystem context within a larger
            diagram's, from `GetMyContextFromRoot`).
        q: six joint positions.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (NUM_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q must be {NUM_JOINTS} finite joint positions, got {q}")
    plant = station.GetSubsystemByName("plant")
    plant_context = station.GetMutableSubsystemContext(plant, station_context)
    plant.SetPositions(plant_context, plant.GetModelInstanceByName(ARM_MODEL_NAME), q)
    plant.SetVelocities(plant_context, plant.GetModelInstanceByName(ARM_MODEL_NAME),
                        np.zeros(NUM_JOINTS))
    reference = station.GetSubsystemByName("servo_reference")
    reference_context = station.GetMutableSubsystemContext(reference, station_context)
    reference_context.SetDiscreteState(np.concatenate([q, np.zeros(NUM_JOINTS)]))
