"""PNG figures of a lab's run with matplotlib: joint motion against the limits, the ee path in
3-D, and quantities over time.

Each function draws one figure from plain arrays and writes it as a PNG; what a lab plots, and
from which of its results, is in `lab_visuals`. Matplotlib runs without a display (Agg).
"""

import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER  # noqa: E402

DPI = 110
LIMIT_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}
REFERENCE_LIMIT_STYLE = {"color": "0.55", "linestyle": ":", "linewidth": 1.0}
# Characters a line of a figure's legend text holds before it is wrapped.
LEGEND_WIDTH = 160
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


# A limit is drawn when it lies within this many times the span of the motion beyond it:
# farther off, drawing it would squash the motion into a flat line (Lab 2's joints move a few
# tenths of a radian in ranges of several radians).
NEAR_LIMIT_SPANS = 0.5
# The least span an axis shows (its unit): a joint that does not move is a flat line in the
# middle, not rounding noise magnified to fill the axis.
MIN_SPANS = {"q": 1e-2, "qdot": 1e-2, "qddot": 1e-2}


@dataclass
class JointLimit:
    """A limit drawn in a joint plot, and the name its ratio is given against.

    Attributes:
        values: (6,) the limit of each joint (a bound at +- value).
        name: short, for the titles ("arm limit", "course limit").
        binds: whether the motion runs under it (red dashes) or it is shown for comparison
            only (grey dots).
    """

    values: np.ndarray
    name: str
    binds: bool = True


def _ratio(ratio: float) -> str:
    # Three decimals say how close a limit is; below a thousandth the digits are noise.
    return f"{ratio:.3f}" if ratio >= 1e-3 else "< 0.001"


def _limit_shown(value: float, low: float, high: float) -> bool:
    span = max(high - low, 0.0)
    reach = NEAR_LIMIT_SPANS * max(span, abs(high), abs(low))
    return low - reach <= value <= high + reach


def _axis_range(values: np.ndarray, shown, minimum_span: float) -> tuple[float, float]:
    """The y range of one axis: the motion and the limits drawn, with a margin."""
    points = np.concatenate([values, np.asarray(shown, dtype=float)])
    low, high = float(points.min()), float(points.max())
    if high - low < minimum_span:
        middle = 0.5 * (low + high)
        low, high = middle - 0.5 * minimum_span, middle + 0.5 * minimum_span
    margin = 0.06 * (high - low)
    return low - margin, high + margin


def PlotJointMotion(path: Path, times, q, v, velocity_limit, acceleration_limit, title: str,
                    reference_velocity_limit=None, reference_acceleration_limit=None,
                    events=(), **names) -> Path:
    """Writes `JointMotionFigure` (same arguments) as a PNG at `path` and returns the path."""
    return _save(JointMotionFigure(times, q, v, velocity_limit, acceleration_limit, title,
                                   reference_velocity_limit, reference_acceleration_limit,
                                   events, **names), path)


def JointMotionFigure(times, q, v, velocity_limit, acceleration_limit, title: str,
                      reference_velocity_limit=None, reference_acceleration_limit=None,
                      events=(), *, velocity_limit_name: str = "limit",
                      acceleration_limit_name: str = "limit",
                      reference_name: str = "course limit", legend: str | None = None):
    """q, qdot and qddot of each joint, scaled to the motion: 3 rows by 6 joints.

    Each axis spans the joint's own motion; a limit is drawn where it is near it (within
    NEAR_LIMIT_SPANS of the motion's extent) and otherwise only named in the title with the
    peak's ratio to it, so that a motion much smaller than the limits is not a flat line.

    Args:
        times: (T,) s; q, v: (T, 6).
        velocity_limit, acceleration_limit: (6,) limits the motion runs under, drawn at +- in
            red dashes where near (None: none). The joint position limits are treated so too.
        title: the figure's title.
        reference_velocity_limit, reference_acceleration_limit: limits shown for comparison
            only (grey dots where near), such as the course's limits in a lab they do not bind.
        events: times to mark with thin vertical lines (e.g. via points, new commands).
        velocity_limit_name, acceleration_limit_name: what the binding limits are, as the
            titles name them ("arm limit", "interface limit", "course limit").
        reference_name: what the comparison limits are.
        legend: the line under the title that explains the limits (default: a generic one).

    Returns:
        The matplotlib figure (its axes: 3 rows of 6).
    """
    times = np.asarray(times, dtype=float)
    q = np.asarray(q, dtype=float).reshape(-1, NUM_JOINTS)
    v = np.asarray(v, dtype=float).reshape(-1, NUM_JOINTS)
    acceleration = JointAccelerations(times, v)

    def limits(binding, binding_name, reference):
        out = []
        if binding is not None:
            out.append(JointLimit(np.asarray(binding, dtype=float), binding_name))
        if reference is not None:
            out.append(JointLimit(np.asarray(reference, dtype=float), reference_name,
                                  binds=False))
        return out

    rows = [
        ("q", "q (rad)", q, None),
        ("qdot", "qdot (rad/s)", v, limits(velocity_limit, velocity_limit_name,
                                            reference_velocity_limit)),
        ("qddot", "qddot (rad/s$^2$)", acceleration,
         limits(acceleration_limit, acceleration_limit_name, reference_acceleration_limit)),
    ]
    figure, axes = plt.subplots(3, NUM_JOINTS, figsize=(18, 10), sharex=True)
    any_hidden = False
    for row, (key, label, values, row_limits) in enumerate(rows):
        for joint in range(NUM_JOINTS):
            ax = axes[row, joint]
            for event in events:
                ax.axvline(event, **EVENT_STYLE)
            series = values[:, joint] if len(values) else np.zeros(1)
            ax.plot(times, values[:, joint], color="tab:blue", linewidth=1.0)
            low, high = float(series.min()), float(series.max())
            if row_limits is None:
                lines = [(POSITION_LOWER[joint], LIMIT_STYLE), (POSITION_UPPER[joint],
                                                                 LIMIT_STYLE)]
            else:
                lines = [(sign * limit.values[joint],
                          LIMIT_STYLE if limit.binds else REFERENCE_LIMIT_STYLE)
                         for limit in row_limits for sign in (-1.0, 1.0)]
            shown = [value for value, _ in lines if _limit_shown(value, low, high)]
            any_hidden |= len(shown) < len(lines)
            for value, style in lines:
                if value in shown:
                    ax.axhline(value, **style)
            ax.set_ylim(*_axis_range(series, shown, MIN_SPANS[key]))
            peak = float(np.max(np.abs(series)))
            if row_limits is None:
                ax.set_title(f"range [{low:.3f}, {high:.3f}]\nlimits [{POSITION_LOWER[joint]:.2f}, "
                             f"{POSITION_UPPER[joint]:.2f}]", fontsize=8)
            elif row_limits:
                ratios = [f"{_ratio(peak / limit.values[joint])} x {limit.name}"
                          for limit in row_limits]
                ax.set_title(f"peak {peak:.3g}\n" + "\n".join(ratios), fontsize=8)
            else:
                ax.set_title(f"peak {peak:.3g}", fontsize=8)
            if row == 0:
                ax.annotate(f"joint {joint + 1}", xy=(0.5, 1.28), xycoords="axes fraction",
                            ha="center", fontsize=10, fontweight="bold")
            if joint == 0:
                ax.set_ylabel(label)
            if row == 2:
                ax.set_xlabel("t (s)")
            ax.grid(True, alpha=0.3)
    if legend is None:
        legend = "red dashes: the limits the motion runs under (joint range, speed, acceleration)"
        if reference_velocity_limit is not None or reference_acceleration_limit is not None:
            legend += f"; grey dots: the {reference_name}s, for comparison"
    if any_hidden:
        legend += ("; each axis is scaled to the motion: a limit far beyond it is not drawn, "
                   "only named in the title with the peak's ratio to it")
    figure.suptitle(f"{title}\n" + textwrap.fill(legend, LEGEND_WIDTH), fontsize=11)
    figure.tight_layout()
    return figure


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
    label: str | None = None


@dataclass
class Ball:
    """A sphere to draw (the Lab 5 bell)."""

    center: np.ndarray
    radius: float
    color: str = "gold"
    label: str | None = None


UNIT_SCALES = {"m": 1.0, "mm": 1e3, "um": 1e6}
UNIT_LABELS = {"m": "m", "mm": "mm", "um": "\u00b5m"}


def PlotEePath(path: Path, points, title: str, **options) -> Path:
    """Writes `EePathFigure` (same arguments) as a PNG at `path` and returns the path."""
    return _save(EePathFigure(points, title, **options), path)


def EePathFigure(points, title: str, planned=None, markers=(), solids=(), units: str = "m",
                 origin=None, break_indices=(), label: str = "simulated ee",
                 start_label: str = "start"):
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
        start_label: the legend of its first point (a black star).

    Returns:
        The matplotlib figure.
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
    ax.scatter(*simulated[0], color="black", marker="*", s=90, label=start_label,
               depthshade=False)
    for marker in markers:
        marked = scaled(marker.points)
        ax.scatter(*marked.T, color=marker.color, marker=marker.marker, s=marker.size,
                   label=marker.label, depthshade=False)
        everything.append(marked)
    angle = np.linspace(0.0, 2.0 * np.pi, 40)
    # Surfaces have no legend entry of their own: a patch of their colour stands in.
    patches = [Patch(facecolor=solid.color, alpha=0.6, label=solid.label) for solid in solids
               if solid.label]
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
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + patches, loc="upper left", fontsize=8)
    figure.tight_layout()
    return figure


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
