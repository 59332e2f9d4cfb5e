"""The Lab 5 scene built from a scenario: table, obstacle, bell and a marker at B."""

import functools
import re
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    CollisionFilterDeclaration,
    Cylinder,
    GeometryId,
    GeometrySet,
    IllustrationProperties,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder

from anno_drake.arm.station import (
    ARM_MODEL_NAME,
    BASE_FRAME_NAME,
    MODELS_DIR,
    AddAnnoArm,
    AddAnnoPackage,
    ApplyArmCollisionFilters,
)
from anno_drake.bell.config import Lab5Scenario

# The table model (parsed from its text, see `_table_sdf`).
TABLE_URL = "package://anno_drake/table.sdf"
OBSTACLE_COLOR = [0.15, 0.55, 0.25, 0.9]
BELL_COLOR = [0.95, 0.75, 0.1, 1.0]
MARKER_COLOR = [0.2, 0.4, 0.95, 0.8]
MARKER_RADIUS = 0.006
# The links that can come near the arm's base: the shoulder column (link 1) sits on it.
BASE_CHECKED_LINKS = ("link2", "link3", "link4", "link5", "link6")


@functools.cache
def _table_sdf() -> str:
    # Drake parses an SDFormat text in about a millisecond but takes a tenth of a second or more
    # for the same model from a file, each time.
    return (MODELS_DIR / "table.sdf").read_text()


def _illustration(color) -> IllustrationProperties:
    properties = IllustrationProperties()
    properties.AddProperty("phong", "diffuse", np.asarray(color, dtype=float))
    return properties


def AddLab5Scene(plant: MultibodyPlant, parser: Parser, scenario: Lab5Scenario,
                 collision: bool = True) -> GeometryId | None:
    """Adds the table, the obstacle (collision and visual), the bell and B (visual only).

    Args:
        plant, parser: the plant, not finalized, and its parser.
        scenario: the scene.
        collision: register the table's and the obstacle's collision geometry (false: visual
            geometry only, for a plant that computes no contact).

    Returns:
        The obstacle's collision geometry id (None without collision geometry).
    """
    AddAnnoPackage(parser)
    table_text = _table_sdf()
    if not collision:
        table_text = re.sub(r"<collision\b.*?</collision>", "", table_text, flags=re.DOTALL)
    (table,) = parser.AddModelsFromString(table_text, "sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("top", table))
    world = plant.world_body()
    obstacle = scenario.obstacle
    X_WO = RigidTransform(np.asarray(obstacle.center, dtype=float))
    shape = Cylinder(obstacle.radius, obstacle.height)
    obstacle_id = None
    if collision:
        obstacle_id = plant.RegisterCollisionGeometry(world, X_WO, shape, "obstacle",
                                                      ProximityProperties())
    plant.RegisterVisualGeometry(world, X_WO, shape, "obstacle_visual", OBSTACLE_COLOR)
    bell = scenario.bell
    plant.RegisterVisualGeometry(world, RigidTransform(np.asarray(bell.center, dtype=float)),
                                 Sphere(bell.radius), "bell", BELL_COLOR)
    plant.RegisterVisualGeometry(world, RigidTransform(np.asarray(scenario.waypoint_b, float)),
                                 Sphere(MARKER_RADIUS), "waypoint_b", MARKER_COLOR)
    return obstacle_id


@dataclass
class Lab5Geometry:
    """A continuous plant of the arm in the Lab 5 scene, for planning and clearance checks.

    Attributes:
        diagram: plant + SceneGraph.
        plant: the plant (6 positions).
        context: the diagram's context; `plant_context` is the plant's within it.
        obstacle_id: the obstacle's collision geometry.
        base_ids: the arm base's collision geometries.
        base_pairs: whether links 2 to 6 are checked against the base in this context (see
            `MakeLab5Geometry`).
    """

    diagram: Diagram
    plant: MultibodyPlant
    context: object
    plant_context: object
    obstacle_id: GeometryId
    base_ids: tuple = field(default=())
    base_pairs: bool = False

    def Clearances(self, q, max_distance: float = 0.1) -> tuple[float, float]:
        """(least distance arm-obstacle, least distance arm-table) at q, from SceneGraph;
        distances beyond max_distance are reported as max_distance."""
        least = self.SceneClearances(q, max_distance)
        return least["obstacle"], least["table"]

    def SceneClearances(self, q, max_distance: float = 0.1) -> dict[str, float]:
        """The least distances at q of the moving arm to each part of the scene, from SceneGraph.

        Args:
            q: six joint positions (rad).
            max_distance: distances beyond it are not computed and reported as it (m).

        Returns:
            {"obstacle": links 1 to 6 to the obstacle (the base, which does not move, is not
            counted), "table": links 2 to 6 to the table, "base": links 2 to 6 to the arm's
            base (max_distance unless made with `base_pairs=True`)} (m; negative in
            penetration).
        """
        self.plant.SetPositions(self.plant_context, q)
        query = self.plant.get_geometry_query_input_port().Eval(self.plant_context)
        least = {"obstacle": max_distance, "table": max_distance, "base": max_distance}
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance):
            ids = (pair.id_A, pair.id_B)
            on_base = ids[0] in self.base_ids or ids[1] in self.base_ids
            if self.obstacle_id in ids:
                kind = None if on_base else "obstacle"
            else:
                kind = "base" if on_base else "table"
            if kind is not None:
                least[kind] = min(least[kind], pair.distance)
        return least


def MakeLab5Geometry(scenario: Lab5Scenario, base_pairs: bool = False) -> Lab5Geometry:
    """Builds the planning/checking plant of the scenario (arm-arm and base-table filtered).

    Args:
        scenario: the scene (only its obstacle matters here).
        base_pairs: in the returned context only, let SceneGraph measure links 2 to 6 against
            the arm's base. Planning and the run's monitor do without them (the arm-arm pairs
            are filtered); a scene check needs them to refuse B or a bell on or next to the base.
    """
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    AddAnnoArm(plant, parser)
    obstacle_id = AddLab5Scene(plant, parser, scenario)
    plant.Finalize()
    ApplyArmCollisionFilters(plant, scene_graph)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    arm = plant.GetModelInstanceByName(ARM_MODEL_NAME)
    base_ids = tuple(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(BASE_FRAME_NAME,
                                                                             arm)))
    if base_pairs:
        links = GeometrySet()
        for name in BASE_CHECKED_LINKS:
            links.Add(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, arm)))
        manager = scene_graph.collision_filter_manager(
            scene_graph.GetMyMutableContextFromRoot(context))
        manager.Apply(CollisionFilterDeclaration().AllowBetween(GeometrySet(list(base_ids)), links))
    return Lab5Geometry(diagram, plant, context, plant.GetMyMutableContextFromRoot(context),
                        obstacle_id, base_ids, base_pairs)
