"""The Anno arm in a Drake diagram: plant, SceneGraph and the servo interfaces.

`MakeArmStation` returns a diagram in the manner of a hardware station: a discrete
MultibodyPlant (1 ms, SAP contact) whose joint actuators are the plant's own PD servos, gravity
compensated by Drake's `InverseDynamics`, behind one of two command interfaces like the course's
ROS controllers:

- "velocity": input `arm.velocity` (6 joint velocities), clipped to the velocity limit and
  integrated into a position reference; the servos get `[q_des; v_des]`, so a constant command
  gives a constant joint speed and a zero command holds still without drift.
- "position": input `arm.position` (6 joint positions). The reference approaches the command
  at no more than the velocity limit (a first-order slew, clipped), through the same
  integrator, and settles on it exactly; the servos get `[q_des; v_des]` of that reference.

Outputs (both interfaces): `arm.state` [q; v], `arm.position_measured`, `arm.velocity_measured`,
`arm.ee_pose_measured` (the ee pose read from the plant, `[x, y, z, roll, pitch, yaw]`),
`arm.position_commanded` and `arm.velocity_commanded` (the servo reference, after clipping),
`arm.desired_state`, `body_poses` and `query_object`.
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
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    Saturation,
)

from anno_drake.limits import HARDWARE_VELOCITY_LIMIT, NUM_JOINTS
from anno_drake.sensors import EePoseSensor

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
ARM_URL = "package://anno_drake/anno.sdf"
LAB5_SCENE_URL = "package://anno_drake/lab5_scene.dmd.yaml"
ARM_MODEL_NAME = "anno"
EE_FRAME_NAME = "ee"
BASE_FRAME_NAME = "base"

INTERFACES = ("position", "velocity")
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")

# Servo stiffness per joint (N m / rad); damping is set for the damping ratio below from the
# arm's mass matrix at home. SAP treats the PD terms implicitly, so these are stable at 1 ms.
DEFAULT_POSITION_GAINS = (800.0, 800.0, 400.0, 100.0, 100.0, 40.0)
DEFAULT_DAMPING_RATIO = 1.0
DEFAULT_POSITION_SLEW_RATE = 20.0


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
        contact_approximation: "sap", "lagged" or "similar" (never TAMSI: it ignores PD gains).
        scene_directives: a `package://` or file URL of model directives to add (e.g. the lab-5
            scene), or None for the arm alone.
        velocity_limit: per-joint clip of the velocity interface (rad/s).
        position_gains: servo stiffness per joint (N m / rad).
        damping_ratio: servo damping as a fraction of critical at the home pose.
        position_slew_rate: gain (1/s) with which the position interface's reference
            approaches the command, its speed clipped to velocity_limit.
        acceleration_feedforward: add inverse-dynamics torque for the reference's
            acceleration (else gravity compensation only).
    """

    interface: str = "position"
    time_step: float = 1e-3
    contact_approximation: str = "sap"
    scene_directives: str | None = None
    velocity_limit: list[float] = field(
        default_factory=lambda: HARDWARE_VELOCITY_LIMIT.tolist()
    )
    position_gains: list[float] = field(default_factory=lambda: list(DEFAULT_POSITION_GAINS))
    damping_ratio: float = DEFAULT_DAMPING_RATIO
    position_slew_rate: float = DEFAULT_POSITION_SLEW_RATE
    acceleration_feedforward: bool = True

    def check(self) -> None:
        """Raises ValueError naming the first bad field."""
        if self.interface not in INTERFACES:
            raise ValueError(f"interface must be one of {INTERFACES}, got {self.interface!r}")
        if self.contact_approximation not in CONTACT_APPROXIMATIONS:
            raise ValueError(
                f"contact_approximation must be one of {CONTACT_APPROXIMATIONS} "
                f"(TAMSI ignores the PD servos), got {self.contact_approximation!r}"
            )
        if not (np.isfinite(self.time_step) and self.time_step > 0):
            raise ValueError(f"time_step must be positive, got {self.time_step!r}")
        for name in ("velocity_limit", "position_gains"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != (NUM_JOINTS,) or not np.all(np.isfinite(values) & (values > 0)):
                raise ValueError(f"{name} must be {NUM_JOINTS} positive numbers, got {values}")
        for name in ("damping_ratio", "position_slew_rate"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")


def _servo_damping(gains: np.ndarray, damping_ratio: float) -> np.ndarray:
    control_plant = MakeArmControlPlant()
    context = control_plant.CreateDefaultContext()
    inertia = np.diag(control_plant.CalcMassMatrix(context))
    return 2.0 * damping_ratio * np.sqrt(gains * inertia)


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

    gains = np.asarray(config.position_gains, dtype=float)
    damping = _servo_damping(gains, config.damping_ratio)
    # (GetJointActuatorIndices(model) is empty before Finalize: filter all actuators instead.)
    arm_actuators = [
        plant.get_mutable_joint_actuator(index)
        for index in plant.GetJointActuatorIndices()
        if plant.get_joint_actuator(index).model_instance() == arm
    ]
    for actuator, p, d in zip(arm_actuators, gains, damping, strict=True):
        actuator.set_controller_gains(PdControllerGains(p=p, d=d))
    plant.Finalize()
    ApplyArmCollisionFilters(plant, scene_graph)

    # Feed-forward torque on the measured state: gravity, and with acceleration_feedforward also
    # M(q) a_ref + C(q, v) v for the reference's acceleration, so that the servos track without
    # the lag a pure PD has. It uses this plant
    # (owned by the diagram, so it lives as long as the system does); the scene is welded, so
    # the arm has all the dofs.
    if plant.num_positions() != NUM_JOINTS or plant.num_velocities() != NUM_JOINTS:
        raise ValueError(
            "the scene must not add degrees of freedom to the station's plant, got "
            f"{plant.num_positions()} positions"
        )
    mode = (InverseDynamics.InverseDynamicsMode.kInverseDynamics
            if config.acceleration_feedforward
            else InverseDynamics.InverseDynamicsMode.kGravityCompensation)
    feedforward = builder.AddNamedSystem("feedforward", InverseDynamics(plant, mode))
    builder.Connect(plant.get_state_output_port(arm),
                    feedforward.get_input_port_estimated_state())
    builder.Connect(feedforward.get_output_port_generalized_force(),
                    plant.get_actuation_input_port(arm))

    limit = np.asarray(config.velocity_limit, dtype=float)
    clip, integrator = _AddVelocityReference(
        builder, plant.get_desired_state_input_port(arm), limit, config.time_step
    )
    if config.acceleration_feedforward:
        # a_ref[n] = (v[n] - v[n-1]) / h, the acceleration over the step now commanded: a
        # discrete linear system with feedthrough (x[n+1] = v[n], y = (v[n] - x[n]) / h).
        # Drake's DiscreteDerivative reports it one step late, which shows as overshoot.
        identity = np.eye(NUM_JOINTS)
        derivative = builder.AddNamedSystem(
            "reference_acceleration",
            LinearSystem(A=np.zeros((NUM_JOINTS, NUM_JOINTS)), B=identity,
                         C=-identity / config.time_step, D=identity / config.time_step,
                         time_period=config.time_step),
        )
        builder.Connect(clip.get_output_port(), derivative.get_input_port())
        builder.Connect(derivative.get_output_port(),
                        feedforward.get_input_port_desired_acceleration())
    builder.ExportOutput(integrator.get_output_port(), "arm.position_commanded")
    builder.ExportOutput(clip.get_output_port(), "arm.velocity_commanded")
    if config.interface == "velocity":
        builder.ExportInput(clip.get_input_port(), "arm.velocity")
    else:
        # A position command is approached at no more than the velocity limit: the reference's
        # speed is k (q_command - q_reference), clipped. (A step fed straight to the servos
        # would swing the arm at tens of rad/s.)
        error_mux = builder.AddNamedSystem(
            "position_error_mux", Multiplexer([NUM_JOINTS, NUM_JOINTS])
        )
        identity = np.eye(NUM_JOINTS)
        slew_gain = config.position_slew_rate * np.hstack([identity, -identity])
        slew = builder.AddNamedSystem("position_slew", MatrixGain(slew_gain))
        builder.Connect(integrator.get_output_port(), error_mux.get_input_port(1))
        builder.Connect(error_mux.get_output_port(), slew.get_input_port())
        builder.Connect(slew.get_output_port(), clip.get_input_port())
        builder.ExportInput(error_mux.get_input_port(0), "arm.position")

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


def _AddVelocityReference(
    builder: DiagramBuilder, desired_state_port, limit: np.ndarray, time_step: float
):
    """Clip -> integrate -> servo target. Returns (clip, integrator).

    The integrator is discrete, q_ref[n+1] = q_ref[n] + h v[n], updated with the plant's step
    h: the command is held over each step, so this is exact, and the whole station stays
    discrete (no continuous state for the simulator to integrate). The servos get
    [q_ref[n] + h v[n]; v[n]]: SAP applies the PD implicitly, driving the positions at the end
    of the step towards the target, so the target is where the reference will be then (with
    q_ref[n] the arm would trail its command by one step).
    """
    clip = builder.AddNamedSystem("velocity_clip", Saturation(-limit, limit))
    identity = np.eye(NUM_JOINTS)
    integrator = builder.AddNamedSystem(
        "velocity_integrator",
        LinearSystem(A=identity, B=time_step * identity, C=identity,
                     D=np.zeros((NUM_JOINTS, NUM_JOINTS)), time_period=time_step),
    )
    mux = builder.AddNamedSystem("desired_state_mux", Multiplexer([NUM_JOINTS, NUM_JOINTS]))
    builder.Connect(clip.get_output_port(), integrator.get_input_port())
    builder.Connect(integrator.get_output_port(), mux.get_input_port(0))
    builder.Connect(clip.get_output_port(), mux.get_input_port(1))
    zeros = np.zeros((NUM_JOINTS, NUM_JOINTS))
    target = builder.AddNamedSystem(
        "servo_target",
        MatrixGain(np.block([[identity, time_step * identity], [zeros, identity]])),
    )
    builder.Connect(mux.get_output_port(), target.get_input_port())
    builder.Connect(target.get_output_port(), desired_state_port)
    builder.ExportOutput(target.get_output_port(), "arm.desired_state")
    return clip, integrator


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
    if station.HasSubsystemNamed("velocity_integrator"):
        integrator = station.GetSubsystemByName("velocity_integrator")
        integrator_context = station.GetMutableSubsystemContext(integrator, station_context)
        integrator_context.SetDiscreteState(q)
