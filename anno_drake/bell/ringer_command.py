"""The bell ringer's planned command: each planned segment's share of the joint velocity command,
and the whole run's when every segment starts on schedule.

The ringer (`anno_drake.bell.ringer`) commands, at time t into a segment, the plan's mean
velocity over the step h the station holds a command for, (q_plan(t + h) - q_plan(t)) / h, plus
K (q_plan(t) - q measured). The planned part, everything but -K q measured, depends on time
alone; this module computes it.
"""

import bisect

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from anno_drake.bell.planner import BellPlan, Segment


class SegmentCommand:
    """A planned segment's share of the velocity command as a function of the time t since the
    segment's start: (q_plan(t + h) - q_plan(t)) / h + K q_plan(t).

    For the planner's cubic (and any C1 piecewise polynomial of degree <= 3) this is one cubic
    per piece, qdot + (h/2) qddot + (h^2/6) qdddot + K q_plan, rebuilt from the plan's values
    and velocities at the breaks (cubic Hermite interpolation reproduces each piece) and
    evaluated by Horner's rule, instead of B-spline evaluations through Drake a step; in the
    last step of a piece it runs the piece on. Other segments are evaluated as written above.

    Args:
        segment: the planned segment.
        step: h (s), how long the station holds each command (its plant step).
        gain: K (1/s), the position feedback.
    """

    def __init__(self, segment: Segment, step: float, gain: float):
        self.segment = segment
        self.duration = segment.duration
        self._step, self._gain = float(step), float(gain)
        # After its end the segment holds its last point at rest.
        self.held = (gain * segment.value(segment.duration)).tolist()
        self._breaks, self._coefficients, positions = self._Cubics()
        if self._coefficients is not None:
            # Per piece, per joint (c0, c1, c2, c3) as floats: Horner's rule on six joints in
            # plain Python avoids numpy's per-call overhead on 6-vectors.
            self._pieces = [[tuple(joint) for joint in piece.tolist()]
                            for piece in self._coefficients]
            self._position_pieces = [[tuple(joint) for joint in piece.tolist()]
                                     for piece in positions]

    @property
    def is_piecewise_cubic(self) -> bool:
        """Whether the command is one cubic per piece (else it is evaluated term by term)."""
        return self._coefficients is not None

    def _Direct(self, t: float) -> np.ndarray:
        segment, h = self.segment, self._step
        value = segment.value(t)
        if t + h <= self.duration:
            mean_velocity = (segment.value(t + h) - value) / h
        else:
            # The last step runs on past the end (into the next segment, or a hold): to second
            # order, as the segment would go on.
            mean_velocity = segment.velocity(t) + 0.5 * h * segment.acceleration(t)
        return mean_velocity + self._gain * value

    def _Cubics(self):
        """(the breaks, the command's coefficients per piece (pieces, 6, 4), lowest power
        first, and the planned positions' likewise) or (None, None, None) where the segment is
        not such a polynomial."""
        breaks, degree = self.segment.pieces()
        if degree > 3 or len(breaks) < 2:
            return None, None, None
        h, K = self._step, self._gain
        coefficients, positions = [], []
        for t0, t1 in zip(breaks[:-1], breaks[1:]):
            span = t1 - t0
            p0, p1 = self.segment.value(t0), self.segment.value(t1)
            m0, m1 = self.segment.velocity(t0), self.segment.velocity(t1)
            # q_plan = a0 + a1 s + a2 s^2 + a3 s^3 with s = t - t0 (cubic Hermite).
            a0, a1 = p0, m0
            a2 = (3.0 * (p1 - p0) / span - 2.0 * m0 - m1) / span
            a3 = (2.0 * (p0 - p1) / span + m0 + m1) / span**2
            # A piece may not be C1 at a break (a linear spline's corners): check that the cubic
            # reproduces the segment inside the piece.
            for fraction in (0.3, 0.7):
                s = fraction * span
                rebuilt = a0 + s * (a1 + s * (a2 + s * a3))
                expected = self.segment.value(t0 + s)
                if np.abs(rebuilt - expected).max() > 1e-12 * (1.0 + np.abs(expected).max()):
                    return None, None, None
            positions.append(np.column_stack([a0, a1, a2, a3]))
            coefficients.append(np.column_stack([
                a1 + h * a2 + h * h * a3 + K * a0, 2.0 * a2 + 3.0 * h * a3 + K * a1,
                3.0 * a3 + K * a2, K * a3,
            ]))
        return breaks, np.array(coefficients), np.array(positions)

    def Polynomials(self, start: float) -> tuple[list, list] | None:
        """The command's pieces shifted to start at `start`.

        Args:
            start: when the segment starts (s).

        Returns:
            (breaks, per piece a (6, 1) array of pydrake Polynomials in the time since the
            piece's start), or None where the segment is not a piecewise cubic.
        """
        if self._breaks is None:
            return None
        pieces = [np.array([[Polynomial(row)] for row in coefficients])
                  for coefficients in self._coefficients]
        return [start + t for t in self._breaks], pieces

    def FollowedWithin(self, t: float, q: list, tolerance: float) -> bool:
        """Whether every joint of `q` is within `tolerance` (rad) of the planned position at t
        (0 <= t <= duration), by the rebuilt cubics in plain floats: a quick check that
        answers only "yes" with certainty. False means "not known": the rebuilt positions differ
        from the segment's own by rounding (checked to 1e-12 when built), so a caller that needs
        the exact lag asks the segment itself, and one that must agree with it to the bit asks
        with a tolerance a little under its own."""
        if self._breaks is None or not 0.0 <= t <= self.duration:
            return False
        index = min(bisect.bisect_right(self._breaks, t), len(self._breaks) - 1) - 1
        s = t - self._breaks[index]
        return all(abs(((a3 * s + a2) * s + a1) * s + a0 - measured) <= tolerance
                   for (a0, a1, a2, a3), measured in zip(self._position_pieces[index], q))

    def __call__(self, t: float) -> list:
        """The command's planned part at t (s since the segment's start), six floats."""
        if not 0.0 <= t <= self.duration:
            return self.held
        if self._breaks is None:
            return self._Direct(t).tolist()
        index = min(bisect.bisect_right(self._breaks, t), len(self._breaks) - 1) - 1
        s = t - self._breaks[index]
        return [((c3 * s + c2) * s + c1) * s + c0 for c0, c1, c2, c3 in self._pieces[index]]


class PlannedCommand:
    """The planned command of a whole ringing: the approach, then swings to the bell and back.

    Segment 0 is the approach (A -> B); odd segments swing to the bell, even ones back to B.

    Args:
        plan: the planned motion.
        step: h (s), how long the station holds each command.
        gain: K (1/s), the position feedback.
    """

    def __init__(self, plan: BellPlan, step: float, gain: float):
        self._segments = tuple(SegmentCommand(segment, step, gain) for segment in
                               (plan.approach, plan.swing, plan.swing.Reversed()))

    def Segment(self, index: int) -> SegmentCommand:
        """The command of the index-th segment of the sequence."""
        return self._segments[0 if index == 0 else 2 - index % 2]

    def Nominal(self, end_time: float) -> PiecewisePolynomial | None:
        """The planned part of the command over a run in which every segment starts at its
        planned time: the approach at 0, then swings one after the other while they start
        before `end_time`, then the last point held.

        Args:
            end_time: no segment starts at or after it (s).

        Returns:
            The command as a piecewise polynomial of time (6 rows), or None where a segment is
            not a piecewise cubic.
        """
        breaks, pieces, start, index = [], [], 0.0, 0
        while True:
            segment = self.Segment(index)
            shifted = segment.Polynomials(start)
            if shifted is None:
                return None
            segment_breaks, segment_pieces = shifted
            breaks.extend(segment_breaks[:-1])
            pieces.extend(segment_pieces)
            start += segment.duration
            index += 1
            if start >= end_time:
                break
        # Then the last point, held (a constant piece; beyond it the trajectory stays constant).
        breaks.extend([start, start + 1.0])
        pieces.append(np.array([[Polynomial([value])] for value in segment.held]))
        return PiecewisePolynomial(pieces, breaks)
