"""Sampling the arm between simulation chunks: a trace of q, v and the ee pose over time.

Labs that log their state (2 to 5) plot from their loggers. Lab 1 runs six short simulations
without loggers; `ArmTrace`, a `SimulationObserver`, samples the station of each between the
chunks of `SimulationProgress` and lays them end to end on one timeline. It reads the station
named "station" in the simulated diagram, as every lab names it.
"""

import numpy as np

from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.harness.progress import SimulationObserver

STATION_NAME = "station"


def _station_outputs(simulator):
    diagram = simulator.get_system()
    station = diagram.GetSubsystemByName(STATION_NAME)
    return station, station.GetOutputPort("arm.state_estimated"), station.GetOutputPort(
        "arm.ee_pose_measured")


class ArmTrace(SimulationObserver):
    """Records (time on the timeline, q, v, ee pose) at every chunk boundary.

    Attributes (after a run, as arrays): times (T,), q (T, 6), v (T, 6), ee_poses (T, 6)
    as [x, y, z, roll, pitch, yaw]; starts: the timeline time at which each simulation began,
    and start_indices: the index of its first sample.
    """

    def __init__(self):
        self._times, self._q, self._v, self._poses = [], [], [], []
        self.starts = []
        self.start_indices = []
        self._ports = None

    def Begin(self, simulator, time_offset: float) -> None:
        self._ports = _station_outputs(simulator)
        self.starts.append(time_offset)
        self.start_indices.append(len(self._times))

    def Sample(self, context, time_offset: float) -> None:
        station, state_port, pose_port = self._ports
        station_context = station.GetMyContextFromRoot(context)
        state = state_port.Eval(station_context)
        self._times.append(time_offset + context.get_time())
        self._q.append(np.array(state[:NUM_JOINTS]))
        self._v.append(np.array(state[NUM_JOINTS:]))
        self._poses.append(np.array(pose_port.Eval(station_context)))

    @property
    def times(self) -> np.ndarray:
        return np.array(self._times)

    @property
    def q(self) -> np.ndarray:
        return np.array(self._q).reshape(-1, NUM_JOINTS)

    @property
    def v(self) -> np.ndarray:
        return np.array(self._v).reshape(-1, NUM_JOINTS)

    @property
    def ee_poses(self) -> np.ndarray:
        return np.array(self._poses).reshape(-1, 6)
