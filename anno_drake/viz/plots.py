"""PNG figures of a lab's run with matplotlib: joint motion against the limits, the ee path in
3-D, and quantities over time.

Each function draws one figure from plain arrays and writes it as a PNG; what a lab plots, and
from which of its results, is in `lab_visuals`. Matplotlib runs without a display (Agg).
"""

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402

from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER  # noqa: E402

DPI = 110
LIMIT_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}
REFERENCE_LIMIT_STYLE = {"color": "0.55", "linestyle": ":", "linewidth": 1.0}
EVENT_STYLE = {"color": "0.6", "linewidth": 0.8, "linestyle": "-", "zorder": 0}


def _save(figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return path


def JointAccelerations(times, v) -> np.ndarray:
    """qddot by finite differences of logged joint velocities (central inside, one-sided at the
    ends); samples at equal times (a new simulation starting) give zero, not a spike."""
    times = np.asarray(times, dtype=float)
    v = np.asarray(v, dtype=float)
    if len(times) < 2:
        return np.zeros_like(v)
    dt = np.diff(times)
    forward = np.where(dt[:, None] > 0, np.diff(v, axis=0) / np.where(dt > 0, dt, 1.0)[:, None],
                       0.0)
    acceleration = np.empty_like(v)
    acceleration[0] = forward[0]
    acceleration[-1] = forward[-1]
    acceleration[1:-1] = 0.5 * (forward[:-1] + forward[1:])
    return acceleration


def PlotJointMotion(path: Path, times, q, v, velocity_limit, acceleration_limit, title: str,
                    reference_velocity_limit=None, reference_acceleration_limit=None,
                    events=()) -> Path:
    """q, qdot and qddot of each joint against its limits: 3 rows by 6 joints.

    Args:
        times: (T,) s; q, v: (T, 6).
        velocity_limit, acceleration_limit: (6,) limits that bind the motion, drawn at +- in
            red dashes (None: none binds). The joint position limits are always drawn.
        reference_velocity_limit, reference_acceleration_limit: limits shown for comparison
            only (grey dots), such as the course's limits in a lab they do not bind.
        events: times to mark with thin vertical lines (e.g. via points, new commands).
    """
    times = np.asarray(times, dtype=float)
    q = np.asarray(q, dtype=float).reshape(-1, NUM_JOINTS)
    v = np.asarray(v, dtype=float).reshape(-1, NUM_JOINTS)
    acceleration = JointAccelerations(times, v)

    def limits(binding, reference):
        out = []
        if binding is not None:
            out.append((np.asarray(binding, dtype=float), LIMIT_STYLE))
        if reference is not None:
            out.append((np.asarray(reference, dtype=float), REFERENCE_LIMIT_STYLE))
        return out

    rows = [
        ("q (rad)", q, [(POSITION_LOWER, POSITION_UPPER, LIMIT_STYLE)]),
        ("qdot (rad/s)", v, [(-limit, limit, style) for limit, style in
                             limits(velocity_limit, reference_velocity_limit)]),
        ("qddot (rad/s$^2$)", acceleration,
         [(-limit, limit, style) for limit, style in
          limits(acceleration_limit, reference_acceleration_limit)]),
    ]
    figure, axes = plt.subplots(3, NUM_JOINTS, figsize=(18, 8.5), sharex=True)
    for row, (label, values, bands) in enumerate(rows):
        for joint in range(NUM_JOINTS):
            ax = axes[row, joint]
            for event in events:
                ax.axvline(event, **EVENT_STYLE)
            ax.plot(times, values[:, joint], color="tab:blue", linewidth=1.0)
            for lower, upper, style in bands:
                ax.axhline(lower[joint], **style)
                ax.axhline(upper[joint], **style)
            peak = np.max(np.abs(values[:, joint])) if len(values) else 0.0
            if row == 0:
                ax.set_title(f"range [{values[:, joint].min():.3f}, "
                             f"{values[:, joint].max():.3f}]", fontsize=8)
            elif bands:
                ratio = peak / bands[0][1][joint]
                kind = "limit" if bands[0][2] is LIMIT_STYLE else "course limit"
                ax.set_title(f"peak {peak:.3g} = {ratio:.3f} x {kind}", fontsize=8)
            else:
                ax.set_title(f"peak {peak:.3g}", fontsize=8)
            if row == 0:
                ax.annotate(f"joint {joint + 1}", xy=(0.5, 1.16), xycoords="axes fraction",
                            ha="center", fontsize=10, fontweight="bold")
            if joint == 0:
                ax.set_ylabel(label)
            if row == 2:
                ax.set_xlabel("t (s)")
            ax.grid(True, alpha=0.3)
    legend = "red dashes: the limits that bind the motion (joint range, speed, acceleration)"
    if reference_velocity_limit is not None or reference_acceleration_limit is not None:
        legend += "; grey dots: the course's motion limits, for comparison (they bind Labs 3, 5)"
    figure.suptitle(f"{title}\n{legend}", fontsize=11)
    figure.tight_layout()
    return _save(figure, path)


@dataclass
class Marker:
    """Labelled points in a 3-D plot."""

    label: str
    points: np.ndarray
    color: str = "tab:green"
    marker: str = "o"
    size: float = 40.0


@dataclass
class Cylinder:
    """An upright cylinder to draw (the Lab 5 obstacle)."""

    center: np.ndarray
    radius: float
    height: float
    color: str = "tab:green"


@dataclass
class Ball:
    """A sphere to draw (the Lab 5 bell)."""

    center: np.ndarray
    radius: float
    color: str = "gold"


UNIT_SCALES = {"m": 1.0, "mm": 1e3, "um": 1e6}
UNIT_LABELS = {"m": "m", "mm": "mm", "um": "\u00b5m"}


def PlotEePath(path: Path, points, title: str, planned=None, markers=(), solids=(),
               units: str = "m", origin=None, break_indices=(),
               label: str = "simulated ee") -> Path:
    """The ee path in 3-D with its targets, the plan and scene objects, at equal axis scales.

    Args:
        points: (N, 3) the simulated ee positions.
        planned: optional (M, 3) planned ee positions.
        markers: Marker instances (targets, waypoints).
        solids: Cylinder and Ball instances.
        units: "m", "mm" or "um" (for motions too small to see in metres).
        origin: (3,) subtracted before scaling (positions are drawn relative to it).
        break_indices: indices where the simulated path is cut (a new simulation starts).
        label: the legend of the simulated path.
    """
    scale = UNIT_SCALES[units]
    shift = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)

    def scaled(values):
        return (np.asarray(values, dtype=float).reshape(-1, 3) - shift) * scale

    figure = plt.figure(figsize=(8.5, 7.5))
    ax = figure.add_subplot(projection="3d")
    everything = [scaled(points)]
    if planned is not None:
        planned = scaled(planned)
        ax.plot(*planned.T, color="tab:blue", linewidth=1.2, linestyle="--", label="planned")
        everything.append(planned)
    simulated = scaled(points)
    bounds = sorted({0, len(simulated), *(int(i) for i in break_indices)})
    for index, (begin, end) in enumerate(zip(bounds, bounds[1:])):
        ax.plot(*simulated[begin:end].T, color="tab:red", linewidth=1.0,
                label=label if index == 0 else None)
    ax.scatter(*simulated[0], color="black", s=25, label="start")
    for marker in markers:
        marked = scaled(marker.points)
        ax.scatter(*marked.T, color=marker.color, marker=marker.marker, s=marker.size,
                   label=marker.label, depthshade=False)
        everything.append(marked)
    angle = np.linspace(0.0, 2.0 * np.pi, 40)
    for solid in solids:
        center = scaled(solid.center)[0]
        if isinstance(solid, Cylinder):
            heights = np.linspace(-0.5, 0.5, 2) * solid.height * scale
            theta, z = np.meshgrid(angle, heights)
            ax.plot_surface(center[0] + solid.radius * scale * np.cos(theta),
                            center[1] + solid.radius * scale * np.sin(theta),
                            center[2] + z, color=solid.color, alpha=0.35, linewidth=0)
            extent = np.array([solid.radius, solid.radius, 0.5 * solid.height]) * scale
        else:
            u, w = np.meshgrid(angle, np.linspace(0.0, np.pi, 20))
            radius = solid.radius * scale
            ax.plot_surface(center[0] + radius * np.cos(u) * np.sin(w),
                            center[1] + radius * np.sin(u) * np.sin(w),
                            center[2] + radius * np.cos(w), color=solid.color, alpha=0.8,
                            linewidth=0)
            extent = np.full(3, solid.radius * scale)
        everything.append(np.vstack([center - extent, center + extent]))
    stacked = np.vstack(everything)
    low, high = stacked.min(axis=0), stacked.max(axis=0)
    middle, half = 0.5 * (low + high), 0.5 * max(float(np.max(high - low)), 1e-9) * 1.08
    ax.set_xlim(middle[0] - half, middle[0] + half)
    ax.set_ylim(middle[1] - half, middle[1] + half)
    ax.set_zlim(middle[2] - half, middle[2] + half)
    ax.set_box_aspect((1, 1, 1))
    unit_label = UNIT_LABELS[units]
    ax.set_xlabel(f"x ({unit_label})")
    ax.set_ylabel(f"y ({unit_label})")
    ax.set_zlabel(f"z ({unit_label})")
    ax.set_title(title, fontsize=11)
    ax.legend(loc="upper left", fontsize=8)
    figure.tight_layout()
    return _save(figure, path)


@dataclass
class Curve:
    """One line of a time plot."""

    label: str
    times: np.ndarray
    values: np.ndarray
    color: str | None = None
    style: str = "-"
    step: bool = False


@dataclass
class Panel:
    """One axes of a time plot.

    Attributes:
        ylabel: the quantity and its unit.
        curves: the lines.
        log: logarithmic y axis (errors spanning decades).
        thresholds: (value, label) horizontal lines (tolerances, bounds).
        events: (time, label) vertical lines; labels of equal text are shown once.
    """

    ylabel: str
    curves: list
    log: bool = False
    thresholds: list = field(default_factory=list)
    events: list = field(default_factory=list)


def PlotTimePanels(path: Path, panels, title: str) -> Path:
    """Panels of quantities over time sharing the time axis, one above the other."""
    figure, axes = plt.subplots(len(panels), 1, figsize=(11, 2.9 * len(panels) + 0.8),
                                sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        shown = set()
        for time, label in panel.events:
            ax.axvline(time, **{**EVENT_STYLE, "color": "tab:purple", "linewidth": 0.9},
                       label=None if label in shown else label)
            shown.add(label)
        for curve in panel.curves:
            values = np.asarray(curve.values, dtype=float)
            if panel.log:
                # Exact zeros (a settled error) cannot be drawn on a log axis.
                values = np.where(values > 0, values, np.nan)
            kwargs = {"label": curve.label, "color": curve.color, "linestyle": curve.style,
                      "linewidth": 1.1}
            if curve.step:
                ax.step(curve.times, values, where="post", **kwargs)
            else:
                ax.plot(curve.times, values, **kwargs)
        for index, (value, label) in enumerate(panel.thresholds):
            ax.axhline(value, color=f"C{3 + index}", linestyle="--", linewidth=1.0, label=label)
        if panel.log:
            ax.set_yscale("log")
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, alpha=0.3, which="both" if panel.log else "major")
        ax.legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("t (s)")
    figure.suptitle(title, fontsize=11)
    figure.tight_layout()
    return _save(figure, path)
