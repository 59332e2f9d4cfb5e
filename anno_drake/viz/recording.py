"""Meshcat for the labs: a live view, recordings, standalone HTML replays and overlays.

The arm and the scene reach Meshcat through the `MeshcatVisualizer` that `MakeArmStation` adds
when given a Meshcat. This module adds what the visualizer does not draw: lines (a planned
path, the trail of the ee, which grows as a replay plays), markers for targets, a camera that
frames the arm, and the recording that `Meshcat.StaticHtml` turns into a page a browser plays
offline.

Recordings: `BeginRecording` before the simulation; the visualizer then records a frame at each
of its publishes, keyed by simulated time. When one run simulates several times from t = 0
(Lab 1), `RecordingTimeline` shifts each simulation along the recording so they play one after
another. `FinishRecording` publishes the animation and writes the HTML.
"""

import logging
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatParams, MeshcatVisualizer, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram

from anno_drake.harness.progress import SimulationObserver
from anno_drake.viz.arm_trace import ArmTrace

FRAMES_PER_SECOND = 32.0
OVERLAY_PATH = "/overlays"
LIVE_TRAIL_PATH = OVERLAY_PATH + "/live_trail"
# Meshcat's default camera: 75 degrees of vertical field of view. Frames are fitted for a
# 4:3 window, so that wider ones only add room at the sides.
CAMERA_FIELD_OF_VIEW = math.radians(75.0)
CAMERA_ASPECT = 4.0 / 3.0
# Direction from the target to the camera: on the arm's right (-y), a little in front of it
# and above, so that the upper arm and forearm, which reach along +x, are seen from the side.
DEFAULT_VIEW_DIRECTION = (0.55, -1.0, 0.6)

PLANNED_PATH_COLOR = Rgba(0.1, 0.45, 0.95, 1.0)
TRAIL_COLOR = Rgba(0.9, 0.2, 0.1, 1.0)
TARGET_COLOR = Rgba(0.1, 0.7, 0.3, 0.9)
SECOND_MARKER_COLOR = Rgba(0.95, 0.55, 0.1, 0.9)
START_MARKER_COLOR = Rgba(0.1, 0.1, 0.1, 0.9)

GROUND_PATH = "/ground"
# The ground: a floor of this size (m) under the arm, with lines every GROUND_LINE_SPACING.
# Meshcat's own grid is hidden instead: framed for a 0.5 m arm, its far edge shows as a band
# of lines near the horizon, and it says nothing about where the arm stands.
GROUND_SIZE = 2.0
GROUND_THICKNESS = 0.01
GROUND_LINE_SPACING = 0.1
GROUND_COLOR = Rgba(0.56, 0.58, 0.61, 1.0)
GROUND_LINE_COLOR = Rgba(0.44, 0.46, 0.49, 1.0)
# The ground's top: a millimetre under the arm's base (z = 0), so that in Lab 5, where the arm
# stands on a table whose top is z = 0, the ground inside the table is hidden by it instead of
# flickering through its top.
GROUND_HEIGHT = -1e-3


def StartMeshcat(port: int | None = None) -> Meshcat:
    """Starts a Meshcat server bound to localhost (the first free port from 7000 by default).

    Drake logs the URL at INFO level; callers print it themselves when a person is to open it.
    """
    params = MeshcatParams()
    params.host = "localhost"
    if port is not None:
        params.port = port
    # Drake logs "listening for connections" at INFO: keep it out of the output; the scripts
    # print the URL themselves when the view is live.
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        return Meshcat(params)
    finally:
        logger.setLevel(level)


def DrawGround(meshcat: Meshcat, height: float = GROUND_HEIGHT) -> None:
    """Hides Meshcat's grid and lays a floor whose top is at z = `height` (m), with lines
    every GROUND_LINE_SPACING, under the arm (at /ground; `SetGroundHeight` moves it)."""
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetObject(f"{GROUND_PATH}/floor", Box(GROUND_SIZE, GROUND_SIZE, GROUND_THICKNESS),
                      GROUND_COLOR)
    # The floor's top a hair below its lines, so that they are drawn on it, not in it.
    meshcat.SetTransform(f"{GROUND_PATH}/floor",
                         RigidTransform([0.0, 0.0, -0.5 * GROUND_THICKNESS - 5e-4]))
    half = 0.5 * GROUND_SIZE
    ticks = np.arange(-half, half + 1e-9, GROUND_LINE_SPACING)
    start = np.array([[-half, tick, 0.0] for tick in ticks]
                     + [[tick, -half, 0.0] for tick in ticks])
    end = np.array([[half, tick, 0.0] for tick in ticks]
                   + [[tick, half, 0.0] for tick in ticks])
    meshcat.SetLineSegments(f"{GROUND_PATH}/lines", start.T, end.T, 1.0, GROUND_LINE_COLOR)
    SetGroundHeight(meshcat, height)


def SetGroundHeight(meshcat: Meshcat, height: float) -> None:
    """Moves the floor drawn by `DrawGround` so that its top is at z = `height` (m)."""
    meshcat.SetTransform(GROUND_PATH, RigidTransform([0.0, 0.0, float(height)]))


def BeginRecording(meshcat: Meshcat, live: bool) -> None:
    """Starts recording; `live` also sends each frame to open browsers as it is recorded."""
    meshcat.StartRecording(frames_per_second=FRAMES_PER_SECOND,
                           set_visualizations_while_recording=live)


class RecordingTimeline(SimulationObserver):
    """Places each simulation at its offset on the shared timeline of the recording."""

    def __init__(self, meshcat: Meshcat):
        self._meshcat = meshcat

    def Begin(self, simulator, time_offset: float) -> None:
        # The recording looks frames up as floor((t - start_time) * fps): a start time of
        # -offset puts simulated time t at t + offset.
        self._meshcat.get_mutable_recording().set_start_time(-time_offset)


def DrawsInMeshcat(system) -> bool:
    """Whether a system is, or a diagram holds at any depth, a MeshcatVisualizer."""
    if isinstance(system, MeshcatVisualizer):
        return True
    return isinstance(system, Diagram) and any(DrawsInMeshcat(child)
                                               for child in system.GetSystems())


class RealtimePacing(SimulationObserver):
    """Paces the simulations it observes that draw in Meshcat to `rate` simulated seconds per
    wall second, so that a live view plays at the speed the arm moves (0: as fast as
    possible). Simulations that draw nothing (the open-loop runs of Labs 2 and 4) are left to
    run as fast as they can: nobody watches them.

    Without it a lab runs as fast as the machine allows, several times faster than real time
    for most labs, too fast to follow in a live view. Pacing only makes the simulator wait:
    what it computes is the same.
    """

    def __init__(self, rate: float = 1.0):
        rate = float(rate)
        if not (math.isfinite(rate) and rate >= 0.0):
            raise ValueError(f"real-time rate must be a finite number >= 0, got {rate}")
        self.rate = rate

    def Begin(self, simulator, time_offset: float) -> None:
        if DrawsInMeshcat(simulator.get_system()):
            simulator.set_target_realtime_rate(self.rate)


class LiveTrail(ArmTrace):
    """Draws the ee's trail so far in the live view after every chunk of simulation."""

    def __init__(self, meshcat: Meshcat):
        super().__init__()
        self._meshcat = meshcat

    def Sample(self, context, time_offset: float) -> None:
        super().Sample(context, time_offset)
        points = self.ee_poses[:, :3]
        if len(points) >= 2:
            self._meshcat.SetLine(LIVE_TRAIL_PATH, points.T, 2.0, TRAIL_COLOR)


def AimCamera(meshcat: Meshcat, points, direction=DEFAULT_VIEW_DIRECTION,
              margin: float = 0.92) -> tuple[np.ndarray, np.ndarray]:
    """Points the default camera at the points' bounding box, close enough that they fill it.

    Args:
        points: (N, 3) points that must be in view (the arm's extent, paths, the scene).
        direction: from the target towards the camera, in the world frame.
        margin: fraction of the half-field of view the points may use.

    Returns:
        (camera position, target) in the world frame.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    back = np.asarray(direction, dtype=float)
    back = back / np.linalg.norm(back)
    right = np.cross(np.array([0.0, 0.0, 1.0]), back)
    right = right / np.linalg.norm(right)
    up = np.cross(back, right)
    tan_vertical = math.tan(0.5 * CAMERA_FIELD_OF_VIEW) * margin
    tan_horizontal = tan_vertical * CAMERA_ASPECT
    relative = points - target
    along = relative @ back
    needed = np.maximum(np.abs(relative @ up) / tan_vertical,
                        np.abs(relative @ right) / tan_horizontal) + along
    distance = max(float(needed.max()), 0.05)
    camera = target + distance * back
    meshcat.SetCameraPose(camera, target)
    return camera, target


def DrawPath(meshcat: Meshcat, name: str, points, rgba: Rgba = PLANNED_PATH_COLOR,
             width: float = 3.0) -> None:
    """A polyline through (N, 3) points at /overlays/<name>."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) >= 2:
        meshcat.SetLine(f"{OVERLAY_PATH}/{name}", points.T, width, rgba)


def DrawMarkers(meshcat: Meshcat, name: str, points, radius: float = 0.006,
                rgba: Rgba = TARGET_COLOR) -> None:
    """Small spheres at (N, 3) points, under /overlays/<name>/<index>."""
    for index, point in enumerate(np.asarray(points, dtype=float).reshape(-1, 3)):
        path = f"{OVERLAY_PATH}/{name}/{index}"
        meshcat.SetObject(path, Sphere(radius), rgba)
        meshcat.SetTransform(path, RigidTransform(point))


def DrawTrail(meshcat: Meshcat, name: str, times, points, rgba: Rgba = TRAIL_COLOR,
              piece_duration: float = 0.5, break_indices=(), width: float = 2.0) -> int:
    """The ee's trail, in pieces that appear in the recording as the replay reaches them.

    The whole trail is in the scene (a live view shows it at once); in the recording each
    piece is hidden until its first time. Call before `FinishRecording`.

    Args:
        times: (N,) timeline times of the points (s, increasing).
        points: (N, 3).
        piece_duration: length of a piece (s): the trail grows in steps of this.
        break_indices: indices at which the trail is cut (where a new simulation starts).

    Returns:
        The number of pieces drawn.
    """
    times = np.asarray(times, dtype=float)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    meshcat.Delete(f"{OVERLAY_PATH}/{name}")
    bounds = sorted({0, len(times), *(int(i) for i in break_indices if 0 < i < len(times))})
    animation = meshcat.get_mutable_recording()
    pieces = 0
    for begin, end in zip(bounds, bounds[1:]):
        piece_of = np.floor((times[begin:end] - times[begin]) / piece_duration)
        starts = [begin] + (begin + 1 + np.flatnonzero(np.diff(piece_of))).tolist()
        for start, stop in zip(starts, starts[1:] + [end]):
            # A piece also takes the last point of the one before, so that they join.
            first = start - 1 if start > begin else start
            if stop - first < 2:
                continue
            path = f"{OVERLAY_PATH}/{name}/{pieces:04d}"
            meshcat.SetLine(path, points[first:stop].T, width, rgba)
            frame = int(math.floor(times[start] * animation.frames_per_second()))
            if frame > 0:
                animation.SetProperty(0, path, "visible", False)
            animation.SetProperty(frame, path, "visible", True)
            pieces += 1
    return pieces


def FinishRecording(meshcat: Meshcat, html_path: Path | None = None) -> Path | None:
    """Stops recording, publishes the animation (live browsers can replay it) and, with a
    path, writes the standalone HTML replay there.

    Returns:
        The path written, or None.
    """
    meshcat.StopRecording()
    meshcat.PublishRecording()
    if html_path is None:
        return None
    html_path = Path(html_path)
    html_path.parent.mkdir(parents=True, exist_ok=True)
    html_path.write_text(meshcat.StaticHtml())
    return html_path
