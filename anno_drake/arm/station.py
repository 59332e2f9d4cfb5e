"""The Anno arm in a Drake diagram: plant, SceneGraph and the joint servos.

`MakeArmStation` returns a `RobotDiagram` in the manner of a hardware station: a discrete
MultibodyPlant (configured by Drake's own `MultibodyPlantConfig`; `DefaultPlantConfig` is 1 ms,
SAP, unsampled output ports) whose joints are driven by computed-torque servos (Drake's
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

The servo is a sub-diagram of its own, "servo" (inputs `command` and `state_estimated`, outputs
`generalized_force`, `desired_state` and `velocity_commanded`). The station's ports are named as
Drake's hardware drivers name theirs; in order:

| port | direction | size | what |
|---|---|---|---|
| `arm.position` or `arm.velocity` | input | 6 | the command of the chosen interface |
| `arm.applied_spatial_force` | input | abstract | external wrenches on bodies (optional) |
| `arm.state_estimated` | output | 12 | [q; v] as measured (the plant's, or the encoder's) |
| `arm.position_measured` | output | 6 | q |
| `arm.velocity_estimated` | output | 6 | v |
| `arm.ee_pose_measured` | output | 6 | the ee pose from the plant, `[x, y, z, roll, pitch, yaw]` |
| `arm.position_commanded` | output | 6 | the servo's reference position |
| `arm.velocity_commanded` | output | 6 | the command the reference moves at (after clipping) |
| `arm.desired_state` | output | 12 | the reference position and the last step's command |
| `arm.torque_commanded` | output | 6 | the torques the servo asks for, before the effort limits |
| `arm.torque_measured` | output | 6 | the actuators' torques, within their effort limits |
| `arm.state_true` | output | 12 | the plant's own [q; v], what the labs' figures measure |
| `body_poses` | output | abstract | the plant's body poses |
| `query_object` | output | abstract | SceneGraph's query object |

A default context is consistent: the arm at rest at `StationConfig.initial_positions` (the
plant's default positions) and the servo's reference there too, so that it holds still.

Why computed torque rather than the plant's own PD servos: with the plant's PD gains SAP
solves a constrained problem at every step, while the same tracking comes from torques computed
outside the plant, and the plant's step stays unconstrained and cheap. The PD term runs on the
state at the start of the step, so its gains are kept well inside the discrete stability limit
(omega h = 0.15 at 1 ms).

The realism profiles' `pid` servo is a PID on the state at the end of each step, built the same
way outside the plant's constraints: an explicit actuation plus joint damping kd + h kp, which
the plant applies implicitly (`_AddPid`); `arm.torque_measured` is then the actuation less that
damping's torque on the step's end velocity.
"""

import re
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
    ApplyMultibodyPlantConfig,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    JointActuatorIndex,
    ModelInstanceIndex,
    SpatialInertia,
)
from pydrake.planning import RobotDiagram, RobotDiagramBuilder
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

from anno_drake.arm.limits import (
    HARDWARE_VELOCITY_LIMIT,
    NUM_JOINTS,
    POSITION_LOWER,
    POSITION_UPPER,
)
from anno_drake.arm.realism import (
    AddEncoder,
    RealismConfig,
    RegularStreamSteps,
    ScheduledCommandStream,
    StreamSample,
)
from anno_drake.arm.sensors import EePoseSensor

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
ARM_URL = "package://anno_drake/anno.sdf"
ARM_MODEL_NAME = "anno"
EE_FRAME_NAME = "ee"
BASE_FRAME_NAME = "base"
SERVO_NAME = "servo"
SERVO_REFERENCE_NAME = "reference"
# The pid servo's clip of its integral term's next value (the term is the reference's state).
SERVO_INTEGRAL_NAME = "integral_clamp"
COMMAND_STREAM_NAME = "command_stream"

INTERFACES = ("position", "velocity")
DEFAULT_TIME_STEP = 1e-3
# Drake's discrete solvers that this station accepts ("tamsi", Drake's fourth, is deprecated).
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
CONTACT_SURFACE_REPRESENTATIONS = ("triangle", "polygon")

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


def AddAnnoArm(plant: MultibodyPlant, parser: Parser | None = None, *,
               mass_scale: float = 1.0, collision: bool = True):
    """Adds the arm to a plant, its base welded to the world origin.

    Args:
        plant: the plant, not finalized.
        parser: its parser (default a new one).
        mass_scale: every link's mass and inertia times this (model error; 1 for the SDF's).
        collision: register the links' collision geometry (false: visual geometry only, and
            the plant then computes no contact for the arm).

    Returns:
        The arm's model instance.
    """
    parser = parser or Parser(plant)
    AddAnnoPackage(parser)
    if mass_scale == 1.0 and collision:
        (model,) = parser.AddModels(url=ARM_URL)
    else:
        text = _ScaledArmSdf(mass_scale)
        if not collision:
            text = re.sub(r"<collision\b.*?</collision>", "", text, flags=re.DOTALL)
        (model,) = parser.AddModelsFromString(text, "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_FRAME_NAME, model))
    return model


def _ScaledArmSdf(mass_scale: float) -> str:
    """The arm's SDF text with every mass and inertia element times `mass_scale`."""
    text = (MODELS_DIR / "anno.sdf").read_text()

    def scaled(match: re.Match) -> str:
        return f"<{match[1]}>{float(match[2]) * mass_scale!r}</{match[1]}>"

    return re.sub(r"<(mass|ixx|iyy|izz|ixy|ixz|iyz)>\s*([-+0-9.eE]+)\s*</\1>", scaled, text)


def MakeArmControlPlant() -> MultibodyPlant:
    """A finalized, continuous plant of the arm alone, for controllers' own kinematics."""
    plant = MultibodyPlant(time_step=0.0)
    AddAnnoArm(plant)
    plant.Finalize()
    return plant


def DefaultPlantConfig(time_step: float = DEFAULT_TIME_STEP) -> MultibodyPlantConfig:
    """The station's plant settings: discrete at `time_step`, SAP, unsampled output ports.

    Args:
        time_step: the plant's discrete step (s).

    Returns:
        A MultibodyPlantConfig to pass to `MakeArmStation` as `plant_config`.
    """
    # Unsampled output ports: with sampled ones (Drake's default) the state the servos and the
    # controllers read during a step is the one sampled at the previous step, a one-step delay
    # that a position feedback loop turns into a lag of a full step behind its plan.
    return MultibodyPlantConfig(
        time_step=time_step,
        discrete_contact_approximation="sap",
        use_sampled_output_ports=False,
    )


def _CheckChoice(name: str, value, choices: tuple[str, ...], note: str = "") -> None:
    if value not in choices:
        listed = ", ".join(repr(choice) for choice in choices)
        raise ValueError(f"{name} must be one of {listed}{note}, got {value!r}")


def _CheckPositive(name: str, value, *, allow_zero: bool = False) -> None:
    number = float(value)
    if not (np.isfinite(number) and (number >= 0.0 if allow_zero else number > 0.0)):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {kind} finite number, got {value!r}")


def CheckPlantConfig(plant_config: MultibodyPlantConfig) -> None:
    """Checks a plant config before Drake sees it (Drake aborts on some bad values).

    Args:
        plant_config: the settings for the station's plant.

    Raises:
        ValueError: in one line naming the first bad field: a time step that is not positive
            and finite (the servo is discrete, so the plant must be too), a discrete contact
            approximation, contact model or surface representation Drake does not know, or a
            contact tolerance that is not positive.
    """
    if not isinstance(plant_config, MultibodyPlantConfig):
        raise ValueError(
            f"plant_config must be a MultibodyPlantConfig, got {type(plant_config).__name__}"
        )
    step = plant_config.time_step
    if not (np.isfinite(step) and step > 0.0):
        raise ValueError(
            f"time_step must be positive and finite (the servo is discrete), got {step!r}"
        )
    _CheckChoice("discrete_contact_approximation", plant_config.discrete_contact_approximation,
                 CONTACT_APPROXIMATIONS, " (Drake's discrete solvers; 'tamsi' is deprecated)")
    _CheckChoice("contact_model", plant_config.contact_model, CONTACT_MODELS)
    _CheckChoice("contact_surface_representation", plant_config.contact_surface_representation,
                 CONTACT_SURFACE_REPRESENTATIONS)
    _CheckPositive("penetration_allowance", plant_config.penetration_allowance)
    _CheckPositive("stiction_tolerance", plant_config.stiction_tolerance)
    _CheckPositive("sap_near_rigid_threshold", plant_config.sap_near_rigid_threshold,
                   allow_zero=True)


@dataclass
class StationConfig:
    """How the simulated arm is built (the plant's own settings are a `MultibodyPlantConfig`).

    Attributes:
        interface: "position" or "velocity" (see the module docstring).
        scene_directives: a `package://` or file URL of model directives to add (a table, say;
            Lab 5 builds its scene from its scenario instead), or None for the arm alone.
        initial_positions: the arm's start pose (rad): the plant's default positions and the
            servo reference's default state, so that a default context is the arm at rest
            there, on its reference.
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
    scene_directives: str | None = None
    initial_positions: list[float] = field(default_factory=lambda: [0.0] * NUM_JOINTS)
    velocity_limit: list[float] = field(
        default_factory=lambda: HARDWARE_VELOCITY_LIMIT.tolist()
    )
    servo_frequency: float = DEFAULT_SERVO_FREQUENCY
    damping_ratio: float = DEFAULT_DAMPING_RATIO
    position_slew_rate: float = DEFAULT_POSITION_SLEW_RATE
    acceleration_feedforward: bool = True
    command_acceleration_limit: float = DEFAULT_COMMAND_ACCELERATION_LIMIT

    def check(self, time_step: float) -> None:
        """Raises ValueError naming the first bad field.

        Args:
            time_step: the plant's step (s), against which the servo's stiffness is checked.
        """
        _CheckChoice("interface", self.interface, INTERFACES)
        _CheckPositive("time_step", time_step)
        q = np.asarray(self.initial_positions, dtype=float)
        if q.shape != (NUM_JOINTS,):
            raise ValueError(
                f"initial_positions must be {NUM_JOINTS} joint positions, got shape {q.shape}"
            )
        for joint in range(NUM_JOINTS):
            lower, upper = POSITION_LOWER[joint], POSITION_UPPER[joint]
            if not (np.isfinite(q[joint]) and lower <= q[joint] <= upper):
                raise ValueError(
                    f"initial_positions[{joint}] (joint {joint + 1}) must be finite and within "
                    f"the joint limits [{lower:g}, {upper:g}] rad, got {float(q[joint])!r}"
                )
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
        h, omega = time_step, self.servo_frequency
        if h * 2.0 * self.damping_ratio * omega > 1.0 or (h * omega) ** 2 > 0.25:
            raise ValueError(
                f"servo_frequency {omega!r} rad/s with damping_ratio {self.damping_ratio!r} is "
                f"too stiff for time step {h!r} s: the explicit servo needs "
                "2 zeta omega h <= 1 and (omega h)^2 <= 0.25"
            )


def MakeArmStation(
    config: StationConfig | None = None,
    *,
    plant_config: MultibodyPlantConfig | None = None,
    add_scene: Callable[[MultibodyPlant, Parser], None] | None = None,
    meshcat=None,
    realism: RealismConfig | None = None,
    collision: bool = True,
) -> RobotDiagram:
    """Builds the simulated arm as a diagram with ports named `arm.<signal>`.

    Args:
        config: how to build it; default: position interface, arm alone, at rest at zero.
        plant_config: the plant's settings; default `DefaultPlantConfig()` (1 ms, SAP,
            unsampled output ports).
        add_scene: optional callback adding more models or geometry to the plant before it is
            finalized (the lab-5 scenario uses it).
        meshcat: if given, a MeshcatVisualizer of the illustration geometry is added inside.
        realism: how the arm departs from the ideal one (`anno_drake.arm.realism`: the servo
            kind, the command stream, the sensors, model error, friction); default ideal.
        collision: give the plant the arm's collision geometry (false: none, so the plant's
            step computes no contact and SceneGraph poses nothing for it at every step; a
            caller that needs distances keeps a query-only copy, as Lab 5 does, and its
            `add_scene` then adds no collision geometry either).

    Returns:
        The RobotDiagram, named "station": `station.plant()` and `station.scene_graph()` (also
        reachable as "plant" and "scene_graph" by `GetSubsystemByName`), the servo as "servo".

    Raises:
        ValueError: naming the bad field of `config` or `plant_config`, or a scene that adds
            degrees of freedom.
    """
    config = config or StationConfig()
    plant_config = DefaultPlantConfig() if plant_config is None else plant_config
    CheckPlantConfig(plant_config)
    config.check(plant_config.time_step)
    realism = RealismConfig() if realism is None else realism
    realism.check(plant_config.time_step)
    if realism.servo == "pid" and plant_config.discrete_contact_approximation not in (
            "sap", "lagged", "similar"):
        raise ValueError("realism.servo 'pid' needs one of Drake's SAP solvers")
    robot_builder = RobotDiagramBuilder(time_step=plant_config.time_step)
    # The plant's own settings (solver, sampled ports), before any model is added.
    ApplyMultibodyPlantConfig(plant_config, robot_builder.plant())
    # The arm and the scene; the plant finalized, its default the arm at rest at the start pose.
    arm = _AddArmAndScene(robot_builder, config, add_scene, realism, collision)
    # The pairs that never touch, or do not matter, left out of collision queries.
    ApplyArmCollisionFilters(robot_builder.plant(), robot_builder.scene_graph())
    # The joint servos between the command and the plant's actuation.
    servo = _AddServo(robot_builder, arm, config, plant_config.time_step, realism)
    # Friction the servos do not know of, on the plant.
    _AddCoulombFriction(robot_builder, arm, realism)
    # The station's ports.
    _ExportPorts(robot_builder, arm, servo, config.interface, realism,
                 plant_config.time_step)
    # A view of the arm and the scene, if asked for.
    if meshcat is not None:
        _AddVisualizer(robot_builder, meshcat)
    station = robot_builder.Build()
    station.set_name("station")
    return station


def _AddArmAndScene(robot_builder: RobotDiagramBuilder, config: StationConfig,
                    add_scene, realism: RealismConfig,
                    collision: bool = True) -> ModelInstanceIndex:
    """Adds the arm and the scene, finalizes the plant, sets the start pose; returns the arm.

    The arm is the real one of the realism profile: its masses scaled, a payload at the tool,
    joint damping, and the `pid` servo's PD terms in the plant's own actuators; with its
    collision geometry unless `collision` is false.
    """
    plant, parser = robot_builder.plant(), robot_builder.parser()
    arm = AddAnnoArm(plant, parser, mass_scale=realism.mass_scale, collision=collision)
    _AddRealArmParts(plant, arm, realism)
    if config.scene_directives is not None:
        directives = LoadModelDirectives(_resolve(parser, config.scene_directives))
        ProcessModelDirectives(directives, plant, parser)
    if add_scene is not None:
        add_scene(plant, parser)
    plant.Finalize()
    if plant.num_positions() != NUM_JOINTS or plant.num_velocities() != NUM_JOINTS:
        raise ValueError(
            "the scene must not add degrees of freedom to the station's plant, got "
            f"{plant.num_positions()} positions"
        )
    # (The default velocities are zero: at rest.)
    plant.SetDefaultPositions(arm, np.asarray(config.initial_positions, dtype=float))
    return arm


# The payload's shape, for its inertia: a small solid sphere centred on the ee frame.
PAYLOAD_RADIUS = 0.02


def _AddRealArmParts(plant: MultibodyPlant, arm: ModelInstanceIndex,
                     realism: RealismConfig) -> None:
    """The profile's changes to the arm before the plant is finalized: the payload (welded
    at the ee frame), and joint damping: the viscous friction, and for the `pid` servo the
    damping its implicit PD adds (`PidJointDamping`).

    The plant treats joint damping implicitly (at the end of the step), which the light wrist
    joints need: an explicit D gain of 1 N m s/rad on joint 6's 1e-5 kg m^2 would diverge
    within a step.
    """
    if realism.payload_mass > 0.0:
        payload = plant.AddRigidBody(
            "payload", arm,
            SpatialInertia.SolidSphereWithMass(float(realism.payload_mass), PAYLOAD_RADIUS))
        plant.WeldFrames(plant.GetFrameByName(EE_FRAME_NAME, arm), payload.body_frame())
    # (The plant lists a model's actuators only once finalized: they are taken in order here.)
    actuators = [plant.get_mutable_joint_actuator(JointActuatorIndex(index))
                 for index in range(plant.num_actuators())]
    actuators = [actuator for actuator in actuators if actuator.model_instance() == arm]
    damping = np.asarray(realism.viscous_friction, dtype=float)
    if realism.servo == "pid":
        damping = damping + PidJointDamping(realism, plant.time_step())
    if np.any(damping):
        for joint, actuator in enumerate(actuators):
            actuator.joint().set_default_damping(float(damping[joint]))


def PidJointDamping(realism: RealismConfig, time_step: float) -> np.ndarray:
    """The joint damping (N m s/rad) that the `pid` servo's implicit PD adds, kd + h kp.

    The PD on the state at the end of the step, with the plant's q+ = q + h v+, is
    kp (q_ref + h u - q+) + kd (u - v+) = [kp (q_ref + h u - q) + kd u] - (kd + h kp) v+:
    an explicit torque, which the servo sends as actuation, and this damping on v+, which the
    plant applies implicitly.

    Args:
        realism: the profile, its `pid` gains.
        time_step: the plant's step h (s).

    Returns:
        kd + h kp, one per joint.
    """
    kp = np.asarray(realism.pid.kp, dtype=float)
    kd = np.asarray(realism.pid.kd, dtype=float)
    return kd + time_step * kp


def EffortLimits(plant: MultibodyPlant, arm: ModelInstanceIndex) -> np.ndarray:
    """The arm's actuators' effort limits (N m), in joint order, as the SDF gives them."""
    return np.array([plant.get_joint_actuator(index).effort_limit()
                     for index in plant.GetJointActuatorIndices(arm)])


def _AddServo(robot_builder: RobotDiagramBuilder, arm, config: StationConfig,
              time_step: float, realism: RealismConfig) -> Diagram:
    """Adds the servo sub-diagram and closes its loop on the plant; returns it.

    The servo holds the torque within the SDF's effort limits. The plant would clip its
    actuation input to them too, which the `pid` servo's actuation must pass: it carries the
    implicit damping's share as well (`_AddPid`), so for it the plant's limits are cleared.
    """
    builder, plant = robot_builder.builder(), robot_builder.plant()
    effort_limits = EffortLimits(plant, arm)
    if realism.servo == "pid":
        for index in plant.GetJointActuatorIndices(arm):
            plant.get_mutable_joint_actuator(index).set_effort_limit(np.inf)
    # With model error the servos keep the nominal arm: the station's plant with the nominal
    # parameters in the context they compute with.
    servo = builder.AddNamedSystem(SERVO_NAME, _MakeServo(
        plant, config, time_step, realism, effort_limits,
        _NominalContext(plant, arm) if realism.has_model_error() else None))
    builder.Connect(plant.get_state_output_port(arm), servo.GetInputPort("state_estimated"))
    builder.Connect(servo.GetOutputPort("generalized_force"),
                    plant.get_actuation_input_port(arm))
    return servo


def _NominalContext(plant: MultibodyPlant, arm: ModelInstanceIndex) -> Context:
    """A context of the station's plant holding the nominal arm's parameters: the SDF's
    masses and inertias, no payload, no joint damping (the model the servos know)."""
    nominal = MakeArmControlPlant()
    nominal_arm = nominal.GetModelInstanceByName(ARM_MODEL_NAME)
    context = plant.CreateDefaultContext()
    for index in plant.GetBodyIndices(arm):
        body = plant.get_body(index)
        if nominal.HasBodyNamed(body.name(), nominal_arm):
            inertia = nominal.GetBodyByName(body.name(), nominal_arm).default_spatial_inertia()
        else:  # the payload
            inertia = SpatialInertia.Zero()
        body.SetSpatialInertiaInBodyFrame(context, inertia)
    for index in plant.GetJointIndices(arm):
        joint = plant.get_joint(index)
        if joint.num_velocities() > 0:
            joint.SetDampingVector(context, np.zeros(joint.num_velocities()))
    return context


def _AddCoulombFriction(robot_builder: RobotDiagramBuilder, arm,
                        realism: RealismConfig) -> None:
    """Dry friction on the joints, -c clip(v / v_c, -1, 1), through the plant's applied
    generalized force (explicit: it acts on the state at the start of the step).

    Raises:
        ValueError: friction too steep for the step on some joint (the explicit ramp would
            make the joint chatter): `coulomb_velocity` must grow.
    """
    if not any(realism.coulomb_friction):
        return
    builder, plant = robot_builder.builder(), robot_builder.plant()
    c = np.asarray(realism.coulomb_friction, dtype=float)
    ramp = float(realism.coulomb_velocity)
    # The ramp's slope c / v_c is an explicit damping: against the joint's own inertia (the
    # mass matrix's diagonal at the start pose) and the implicit damping (the joints' own: the
    # viscous friction and the `pid` servo's kd + h kp), it must stay within the explicit
    # step's stability, with a margin of 2.
    context = plant.CreateDefaultContext()
    inertia = np.diag(plant.CalcMassMatrix(context))
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(arm)]
    damping = np.concatenate([joint.GetDampingVector(context) for joint in joints
                              if joint.num_velocities() > 0])
    h = plant.time_step()
    allowed = inertia + h * damping
    if np.any(h * c / ramp > allowed):
        joint = int(np.argmax(h * c / ramp / allowed))
        raise ValueError(
            f"realism.coulomb_friction[{joint}] {c[joint]:g} N m over coulomb_velocity "
            f"{ramp:g} rad/s is too steep for joint {joint + 1} at time step {h:g} s: "
            f"coulomb_velocity must be at least {h * c[joint] / allowed[joint]:.3g} rad/s")
    select = np.hstack([np.zeros((NUM_JOINTS, NUM_JOINTS)), np.eye(NUM_JOINTS) / ramp])
    scaled = builder.AddNamedSystem("friction_velocity", MatrixGain(select))
    builder.Connect(plant.get_state_output_port(arm), scaled.get_input_port())
    ramp_clip = builder.AddNamedSystem("friction_ramp", Saturation(
        np.full(NUM_JOINTS, -1.0), np.full(NUM_JOINTS, 1.0)))
    builder.Connect(scaled.get_output_port(), ramp_clip.get_input_port())
    torque = builder.AddNamedSystem("coulomb_friction", MatrixGain(-np.diag(c)))
    builder.Connect(ramp_clip.get_output_port(), torque.get_input_port())
    builder.Connect(torque.get_output_port(), plant.get_applied_generalized_force_input_port())


def _AddActuatorTorque(robot_builder: RobotDiagramBuilder, arm, realism: RealismConfig,
                       time_step: float):
    """The torque the actuators deliver in the step about to be taken; returns its port.

    The plant's net actuation, less for the `pid` servo its implicit damping on the step's
    end velocity, (kd + h kp) v+ with v+ = v + h vdot (the plant's acceleration output, like
    its other unsampled outputs, is that of the step from the current state).
    """
    builder, plant = robot_builder.builder(), robot_builder.plant()
    actuation = plant.get_net_actuation_output_port(arm)
    if realism.servo != "pid":
        return actuation
    h = time_step
    damping = np.diag(PidJointDamping(realism, h))
    inputs = builder.AddNamedSystem("actuator_torque_mux", Multiplexer(
        [NUM_JOINTS, 2 * NUM_JOINTS, NUM_JOINTS]))
    builder.Connect(actuation, inputs.get_input_port(0))
    builder.Connect(plant.get_state_output_port(arm), inputs.get_input_port(1))
    builder.Connect(plant.get_generalized_acceleration_output_port(arm),
                    inputs.get_input_port(2))
    # [a; q; v; vdot] -> a - D (v + h vdot)
    torque = builder.AddNamedSystem("actuator_torque", MatrixGain(np.hstack([
        np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS)), -damping, -h * damping])))
    builder.Connect(inputs.get_output_port(), torque.get_input_port())
    return torque.get_output_port()


def _ExportPorts(robot_builder: RobotDiagramBuilder, arm, servo: Diagram,
                 interface: str, realism: RealismConfig, time_step: float) -> None:
    """Exports the station's ports, in the module docstring's order.

    The measured state is the plant's, or the encoder's (quantised, noisy) when the realism
    profile has one; the servos read the plant's (the joints' own controllers, on their motor
    encoders).
    """
    builder, plant = robot_builder.builder(), robot_builder.plant()
    scene_graph = robot_builder.scene_graph()
    builder.ExportInput(servo.GetInputPort("command"), f"arm.{interface}")
    # Forces from outside the arm (a push, `anno_drake.arm.faults`); left unconnected, none.
    builder.ExportInput(plant.get_applied_spatial_force_input_port(),
                        "arm.applied_spatial_force")

    true_state = state = plant.get_state_output_port(arm)
    if realism.has_encoder():
        state = AddEncoder(builder, realism, time_step, state)
    builder.ExportOutput(state, "arm.state_estimated")
    demux = builder.AddNamedSystem("state_demux", Demultiplexer([NUM_JOINTS, NUM_JOINTS]))
    builder.Connect(state, demux.get_input_port())
    builder.ExportOutput(demux.get_output_port(0), "arm.position_measured")
    builder.ExportOutput(demux.get_output_port(1), "arm.velocity_estimated")
    sensor = builder.AddNamedSystem(
        "ee_pose_sensor", EePoseSensor(plant, plant.GetFrameByName(EE_FRAME_NAME, arm))
    )
    builder.Connect(scene_graph.get_query_output_port(), sensor.get_input_port())
    builder.ExportOutput(sensor.get_output_port(), "arm.ee_pose_measured")

    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    desired_state = servo.GetOutputPort("desired_state")
    position_reference = builder.AddNamedSystem(
        "position_reference", MatrixGain(np.hstack([identity, zeros]))
    )
    builder.Connect(desired_state, position_reference.get_input_port())
    builder.ExportOutput(position_reference.get_output_port(), "arm.position_commanded")
    builder.ExportOutput(servo.GetOutputPort("velocity_commanded"), "arm.velocity_commanded")
    builder.ExportOutput(desired_state, "arm.desired_state")
    builder.ExportOutput(servo.GetOutputPort("torque_commanded"), "arm.torque_commanded")
    builder.ExportOutput(_AddActuatorTorque(robot_builder, arm, realism, time_step),
                         "arm.torque_measured")
    builder.ExportOutput(true_state, "arm.state_true")

    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")


def _AddVisualizer(robot_builder: RobotDiagramBuilder, meshcat) -> None:
    """Adds a MeshcatVisualizer of the illustration geometry."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role

    MeshcatVisualizer.AddToBuilder(
        robot_builder.builder(), robot_builder.scene_graph(), meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration),
    )


def _MakeServo(plant: MultibodyPlant, config: StationConfig, time_step: float,
               realism: RealismConfig, effort_limits: np.ndarray,
               nominal_context: Context | None = None) -> Diagram:
    """The joint servo as a diagram named "servo".

    Inputs `command` (6: joint positions or velocities, as the interface) and `state_estimated`
    (12: the plant's [q; v]); outputs `generalized_force` (6, the plant's actuation),
    `desired_state` (12: the reference [q_ref; u_prev]), `velocity_commanded` (6: the command
    the reference moves at this step, after the interface's limits) and `torque_commanded`
    (6: the torques asked for, before the effort limits).

    Inside: the command stream of the realism profile (when it has one: a regular stream's
    sample-and-hold, its register in the reference, or a `ScheduledCommandStream`; named
    COMMAND_STREAM_NAME but for a register alone), the command interface
    (the velocity interface's clip and rate limit, or the position interface's slew), the
    reference integrator, then either the computed torque (the acceleration gain and Drake's
    InverseDynamics on `plant`, which the station or the caller owns, with the parameters of
    `nominal_context` when given; the scene is welded, so the arm has all the plant's dofs)
    clipped to the effort limits, or the PID's explicit part (`_AddPid`).
    """
    builder = DiagramBuilder()
    n = NUM_JOINTS
    limit = np.asarray(config.velocity_limit, dtype=float)
    clip = builder.AddNamedSystem("velocity_clip", Saturation(-limit, limit))
    initial = np.asarray(config.initial_positions, dtype=float)
    # What the stream holds at rest at the start: the pose, or no motion.
    held = initial if config.interface == "position" else np.zeros(n)
    # A regular stream: a sample-and-hold (P steps, none for P = 0) and a register of r
    # commands, which the reference carries; any other stream a system of its own.
    regular = RegularStreamSteps(realism, time_step)
    sample_steps, register = regular or (0, 0)
    # The pid servo's integral term is kept in the reference too.
    integral = realism.servo == "pid"
    reference, acceleration = _ServoReference(config, time_step, register, integral)
    reference = builder.AddNamedSystem(SERVO_REFERENCE_NAME, reference)
    reference.configure_default_state(_ReferenceState(initial, held, integral, register))
    reference_input = reference.get_input_port()
    desired_state = reference.get_output_port()
    lab_command = integral_state = integral_next = None
    # [u; z_next; s] in, [q_ref; u_prev; z; the register's oldest] out, as the reference has.
    parts = [n] * (integral + bool(register))
    if parts:
        inputs = builder.AddNamedSystem("reference_input", Multiplexer([n] + parts))
        builder.Connect(inputs.get_output_port(), reference_input)
        outputs = builder.AddNamedSystem("reference_output",
                                         Demultiplexer([2 * n] + parts))
        builder.Connect(reference.get_output_port(), outputs.get_input_port())
        reference_input, desired_state = inputs.get_input_port(0), outputs.get_output_port(0)
        if integral:
            integral_next, integral_state = inputs.get_input_port(1), outputs.get_output_port(1)
        if register:
            stream_input = inputs.get_input_port(len(parts))
            lab_command = outputs.get_output_port(len(parts))
    if sample_steps:
        sample = builder.AddNamedSystem(COMMAND_STREAM_NAME,
                                        StreamSample(sample_steps, time_step, held))
        builder.ExportInput(sample.get_input_port(), "command")
        if register:
            builder.Connect(sample.get_output_port(), stream_input)
        else:
            lab_command = sample.get_output_port()
    elif register:
        builder.ExportInput(stream_input, "command")
    elif realism.has_command_stream():
        stream = builder.AddNamedSystem(COMMAND_STREAM_NAME,
                                        ScheduledCommandStream(realism, time_step, held))
        builder.ExportInput(stream.get_input_port(), "command")
        lab_command = stream.get_output_port()
    if config.interface == "velocity":
        if lab_command is None:
            builder.ExportInput(clip.get_input_port(), "command")
        else:
            builder.Connect(lab_command, clip.get_input_port())
        command = _AddCommandRateLimit(builder, config, time_step, clip.get_output_port(),
                                       desired_state)
    else:
        command = _AddPositionSlew(builder, config, time_step, clip, desired_state,
                                   lab_command)
    builder.Connect(command, reference_input)

    acceleration_input = builder.AddNamedSystem(
        "acceleration_input", Multiplexer([NUM_JOINTS, 2 * NUM_JOINTS, 2 * NUM_JOINTS])
    )
    builder.Connect(command, acceleration_input.get_input_port(0))
    builder.Connect(desired_state, acceleration_input.get_input_port(1))
    builder.ExportInput(acceleration_input.get_input_port(2), "state_estimated")
    if realism.servo == "pid":
        force, demanded = _AddPid(builder, realism, time_step, effort_limits,
                                  acceleration_input, integral_state, integral_next)
    else:
        inverse_dynamics = builder.AddNamedSystem(
            "inverse_dynamics",
            InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kInverseDynamics,
                            nominal_context),
        )
        builder.ConnectInput("state_estimated",
                             inverse_dynamics.get_input_port_estimated_state())
        acceleration = builder.AddNamedSystem("acceleration", acceleration)
        builder.Connect(acceleration_input.get_output_port(), acceleration.get_input_port())
        builder.Connect(acceleration.get_output_port(),
                        inverse_dynamics.get_input_port_desired_acceleration())
        demanded = inverse_dynamics.get_output_port_generalized_force()
        # The actuators saturate: a torque within the limits passes unchanged, to the bit.
        effort = builder.AddNamedSystem("effort_limit",
                                        Saturation(-effort_limits, effort_limits))
        builder.Connect(demanded, effort.get_input_port())
        force = effort.get_output_port()

    builder.ExportOutput(force, "generalized_force")
    builder.ExportOutput(desired_state, "desired_state")
    builder.ExportOutput(command, "velocity_commanded")
    builder.ExportOutput(demanded, "torque_commanded")
    servo = builder.Build()
    servo.set_name(SERVO_NAME)
    return servo


def _AddPid(builder: DiagramBuilder, realism: RealismConfig, time_step: float,
            effort_limits: np.ndarray, acceleration_input, integral_state, integral_next):
    """The `pid` servo's actuation and its demanded torque; returns their ports.

    `acceleration_input` gives [u; q_ref; u_prev; q; v]; the integral term z is the servo
    reference's (`_ServoReference`): `integral_state` its output, `integral_next` the input
    its next value goes to.

    The PID acts on the state at the end of the step, as a joint's own servo loop running
    much faster than the plant's step would: with q+ = q + h v+ (the plant's step),

        tau = kp (q_ref + h u - q+) + kd (u - v+) + z
            = [kp (q_ref + h u - q) + kd u + z] - D v+,    D = kd + h kp,

    u the step's command. The bracket is explicit, on the state at the start of the step:
    it is the actuation. -D v+ is joint damping the plant applies implicitly
    (`PidJointDamping`, set in `_AddRealArmParts`), stable on the wrist's 1e-5 kg m^2 joints
    where an explicit D diverges. The integral term is z[n+1] = clip(z[n] + ki h (q_ref - q),
    +-integral_clamp) (the clamp bounds the term's effort, as ROS's i_clamp, and stops it
    winding up).

    The effort limit L bounds the total the joint gets, actuation - D v+: the actuation is
    clipped to [-L + D v, L + D v], with the start of the step's v standing in for v+ (the
    total then exceeds L by at most D (v - v+) in a step where the clip acts). The demanded
    torque reported is kp (q_ref - q) + kd (u_prev - v) + z, on the state at the start of the
    step, before the limits.
    """
    h = time_step
    kp, ki, kd, clamp = (np.asarray(getattr(realism.pid, key), dtype=float)
                         for key in ("kp", "ki", "kd", "integral_clamp"))
    damping = PidJointDamping(realism, h)
    limits = np.asarray(effort_limits, dtype=float)
    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    integral_input = builder.AddNamedSystem(
        "integral_input", Multiplexer([NUM_JOINTS, 5 * NUM_JOINTS]))
    builder.Connect(integral_state, integral_input.get_input_port(0))
    builder.Connect(acceleration_input.get_output_port(), integral_input.get_input_port(1))
    # [z; u; q_ref; u_prev; q; v] -> z + ki h (q_ref - q)
    step = builder.AddNamedSystem("integral_step", MatrixGain(np.hstack([
        identity, zeros, h * np.diag(ki), zeros, -h * np.diag(ki), zeros])))
    builder.Connect(integral_input.get_output_port(), step.get_input_port())
    bounded = builder.AddNamedSystem(SERVO_INTEGRAL_NAME, Saturation(-clamp, clamp))
    builder.Connect(step.get_output_port(), bounded.get_input_port())
    builder.Connect(bounded.get_output_port(), integral_next)
    state = integral_input.get_output_port()
    demand = builder.AddNamedSystem("pid_torque", MatrixGain(np.hstack([
        identity, zeros, np.diag(kp), np.diag(kd), -np.diag(kp), -np.diag(kd)])))
    builder.Connect(state, demand.get_input_port())
    # [z; u; q_ref; u_prev; q; v] -> kp (q_ref + h u - q) + kd u + z
    explicit_gain = np.hstack([identity, np.diag(h * kp + kd), np.diag(kp), zeros,
                               -np.diag(kp), zeros])
    explicit = builder.AddNamedSystem("pid_actuation", MatrixGain(explicit_gain))
    builder.Connect(state, explicit.get_input_port())
    # The clip's slack: r = L + D v - a >= 0 and s = -L + D v - a <= 0 within the limits.
    on_velocity = np.hstack([np.zeros((NUM_JOINTS, 5 * NUM_JOINTS)), np.diag(damping)])
    slack = on_velocity - explicit_gain
    actuation = _AddExactClip(builder, "effort_limit", explicit.get_output_port(), state,
                              np.vstack([slack, slack]), np.concatenate([limits, -limits]))
    return actuation, demand.get_output_port()


def _AddPositionSlew(builder: DiagramBuilder, config: StationConfig, time_step: float,
                     clip: Saturation, desired_state, command=None):
    """The position interface: exports the servo's `command` input (or connects `command`, the
    command stream's output, to it) and returns the velocity command's port.

    The reference's speed is k (q_command - q_reference), clipped to the velocity limit (a step
    fed straight to the servos would swing the arm at tens of rad/s), and its change per step
    is clipped to k v_max h: an acceleration limit the slew's own exponential approach never
    reaches, so it only shapes the start of a move (the servos' torque then stays within the
    joints' effort limits, and the arm does not overshoot the speed limit catching up).
    """
    identity, zeros = np.eye(NUM_JOINTS), np.zeros((NUM_JOINTS, NUM_JOINTS))
    k, h = config.position_slew_rate, time_step
    limit = np.asarray(config.velocity_limit, dtype=float)
    error_mux = builder.AddNamedSystem(
        "position_error_mux", Multiplexer([NUM_JOINTS, 2 * NUM_JOINTS])
    )
    if command is None:
        builder.ExportInput(error_mux.get_input_port(0), "command")
    else:
        builder.Connect(command, error_mux.get_input_port(0))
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


def _AddCommandRateLimit(builder: DiagramBuilder, config: StationConfig, time_step: float,
                         command, desired_state):
    """The velocity interface's command, its change per step limited to a_max h; returns
    the limited command's port.

    A command that jumps asks the servos for the jump over one step: a reversal from -3 to
    3 rad/s is 6000 rad/s^2, the joints' effort limits cut the torque, the arm falls behind
    its reference and would overshoot the velocity limit catching up (and the reaction
    torques throw the light wrist joints about). A command that changes by less than a_max h
    a step passes unchanged, to the bit.
    """
    h = time_step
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


def _ServoReference(config: StationConfig, time_step: float, register: int = 0,
                    integral: bool = False) -> tuple[LinearSystem, MatrixGain]:
    """The servos' reference and desired acceleration: (reference, acceleration).

    `reference`, a discrete linear system with state and output [q_ref; u_prev], the reference
    position and the velocity command of the last step, updated with the plant's step h as
    q_ref[n+1] = q_ref[n] + h u[n], u_prev[n+1] = u[n] (the command is held over each step, so
    the integration is exact); input u, the clipped command.

    The reference carries the servo's other state at the plant's step too, after
    [q_ref; u_prev]: with `integral`, the pid servo's integral term z, z[n+1] = z_next[n]
    (`_AddPid` computes z_next); with a regular command stream's register of r > 0 commands
    (`RegularStreamSteps`), the register, oldest first, which each step moves up one command
    and takes the stream's newest, s. Input [u; z_next; s], output [q_ref; u_prev; z; the
    register's oldest], the command the servos read (each part only when there). (One
    discrete system at the plant's step, not three: each costs the simulator a pass over
    everything downstream of it, the whole station.)

    `acceleration`, a gain from [u; q_ref; u_prev; q; v] (with the measured state) to

        vd = (u - u_prev) / h + kp (q_ref - q) + kd (u_prev - v).

    The plant's step is semi-implicit Euler, v[n+1] = v[n] + h vd, q[n+1] = q[n] + h v[n+1],
    and the computed torque gives it exactly vd; so an arm on its reference (q = q_ref,
    v = u_prev) stays on it to rounding, and any error decays as the PD loop's
    (kp = omega^2, kd = 2 zeta omega). Without acceleration feed-forward the first term is left
    out. (Two systems, not one: the reference has no feedthrough, which the position
    interface's slew needs.)
    """
    h = time_step
    omega, zeta = config.servo_frequency, config.damping_ratio
    kp, kd = omega**2, 2.0 * zeta * omega
    feedforward = 1.0 / h if config.acceleration_feedforward else 0.0
    identity = np.eye(NUM_JOINTS)
    n, z, size = NUM_JOINTS, NUM_JOINTS * integral, NUM_JOINTS * register
    states, kept = 2 * n + z + size, 2 * n + z  # kept: the states that are outputs
    stream = n if register else 0
    A = np.zeros((states, states))
    B = np.zeros((states, n + z + stream))
    C = np.zeros((kept + stream, states))
    A[:n, :n] = identity
    B[:n, :n], B[n:2 * n, :n] = h * identity, identity
    B[2 * n:kept, n:n + z] = np.eye(z)
    C[:kept, :kept] = np.eye(kept)
    if register:
        A[kept:, kept:] = np.eye(size, k=n)
        B[-n:, n + z:] = identity
        C[kept:, kept:kept + n] = identity
    reference = LinearSystem(A=A, B=B, C=C, D=np.zeros((C.shape[0], B.shape[1])),
                             time_period=h)
    acceleration = MatrixGain(np.hstack([
        feedforward * identity, kp * identity, (kd - feedforward) * identity,
        -kp * identity, -kd * identity,
    ]))
    return reference, acceleration


def _ReferenceState(q, held, integral: bool, register: int) -> np.ndarray:
    """The servo reference's state (`_ServoReference`) of an arm at rest at q: [q; 0], the
    integral term (0) with `integral`, and a register of `register` commands holding `held`."""
    return np.concatenate([q, np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS * integral),
                           np.tile(held, register)])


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
    """Puts the arm at rest at q, with the servo reference at q too.

    (A default context is already at rest at the config's `initial_positions`; this moves a
    context to another pose.)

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
    arm = plant.GetModelInstanceByName(ARM_MODEL_NAME)
    plant_context = station.GetMutableSubsystemContext(plant, station_context)
    plant.SetPositions(plant_context, arm, q)
    plant.SetVelocities(plant_context, arm, np.zeros(NUM_JOINTS))
    servo = station.GetSubsystemByName(SERVO_NAME)
    servo_context = station.GetMutableSubsystemContext(servo, station_context)
    # The stream holds the command of an arm at rest at q: q itself for the position
    # interface, no motion for the velocity one.
    held = q if station.HasInputPort("arm.position") else np.zeros(NUM_JOINTS)
    reference = servo.GetSubsystemByName(SERVO_REFERENCE_NAME)
    reference_context = servo.GetMutableSubsystemContext(reference, servo_context)
    # [q_ref; u_prev], the pid servo's integral term (zero) and a regular stream's register,
    # if the reference carries them.
    integral = servo.HasSubsystemNamed(SERVO_INTEGRAL_NAME)
    register = (reference_context.get_discrete_state_vector().size() // NUM_JOINTS - 2
                - integral)
    reference_context.SetDiscreteState(_ReferenceState(q, held, integral, register))
    if servo.HasSubsystemNamed(COMMAND_STREAM_NAME):
        stream = servo.GetSubsystemByName(COMMAND_STREAM_NAME)
        stream_context = servo.GetMutableSubsystemContext(stream, servo_context)
        if isinstance(stream, LinearSystem):  # a regular stream's sample-and-hold
            stream_context.SetDiscreteState(held)
        else:
            stream.SetCommand(stream_context, held)
