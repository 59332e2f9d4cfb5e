"""The Lab 5 scene built from a scenario: table, obstacle, bell and a marker at B."""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Cylinder,
    GeometryId,
    IllustrationProperties,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder

from anno_drake.arm import AddAnnoArm, AddAnnoPackage, ApplyArmCollisionFilters
from anno_drake.scenario import Lab5Scenario

TABLE_URL = "package://anno_drake/table.sdf"
OBSTACLE_COLOR = [0.15, 0.55, 0.25, 0.9]
BELL_COLOR = [0.95, 0.75, 0.1, 1.0]
MARKER_COLOR = [0.2, 0.4, 0.95, 0.8]
MARKER_RADIUS = 0.006


def _illustration(color) -> IllustrationProperties:
    properties = IllustrationProperties()
    properties.AddProperty("phong", "diffuse", np.asarray(color, dtype=float))
    return properties


def AddLab5Scene(plant: MultibodyPlant, parser: Parser, scenario: Lab5Scenario) -> GeometryId:
    """Adds the table, the obstacle (collision and visual), the bell and B (visual only).

    Returns:
        The obstacle's collision geometry id.
    """
    AddAnnoPackage(parser)
    (table,) = parser.AddModels(url=TABLE_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("top", table))
    world = plant.world_body()
    obstacle = scenario.obstacle
    X_WO = RigidTransform(np.asarray(obstacle.center, dtype=float))
    shape = Cylinder(obstacle.radius, obstacle.height)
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
    """

    diagram: Diagram
    plant: MultibodyPlant
    context: object
    plant_context: object
    obstacle_id: GeometryId

    def Clearances(self, q, max_distance: float = 0.1) -> tuple[float, float]:
        """(least distance arm-obstacle, least distance arm-table) at q, from SceneGraph;
        distances beyond max_distance are reported as max_distance."""
        self.plant.SetPositions(self.plant_context, q)
        query = self.plant.get_geometry_query_input_port().Eval(self.plant_context)
        obstacle, table = max_distance, max_distance
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance):
            if self.obstacle_id in (pair.id_A, pair.id_B):
                obstacle = min(obstacle, pair.distance)
            else:
                table = min(table, pair.distance)
        return obstacle, table


def MakeLab5Geometry(scenario: Lab5Scenario) -> Lab5Geometry:
    """Builds the planning/checking plant of the scenario (arm-arm and base-table filtered)."""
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
    return Lab5Geometry(diagram, plant, context, plant.GetMyMutableContextFromRoot(context),
                        obstacle_id)
