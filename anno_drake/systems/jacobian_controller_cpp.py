"""The built-in Jacobian controller's law as Drake's C++ systems: no Python at a sample.

A measured experiment, not the labs' controller: `benchmarks/bench_velocity.py --cpp-chain`
times it against `JacobianVelocityController` in Lab 2's diagram, and it costs more than the
Python controller it was to replace (README, Speed: the velocity labs). It is kept because
it computes the same command (tests/test_jacobian_cpp.py), so that the measurement can be
repeated, and as the shape a faster evaluator of Drake's symbolic expressions would slot into.

The same law as `JacobianVelocityController` (qdot = J^-1 (V_des + K error), scaled into the
velocity limits), evaluated by a chain of stateless `SymbolicVectorSystem`s, whose expressions
Drake evaluates in C++, and held by a `ZeroOrderHold` at the controller's period:

    inputs -> trig -> arm -> frame -> blocks -> angle -> right_hand_side -> solve_arm
           -> solve_wrist -> ratio -> limits -> switch -> hold -> first_sample -> command
                           damped (Python) -----^

Drake evaluates each output's expression tree on its own, without sharing subexpressions, so
the law is cut into stages that each hand the next one small named results:

- trig: cos and sin of the joints, of theta23 and of the desired pose's angles;
- arm: the wrist centre, R_36's columns, the desired rotation;
- frame: R_WE, the position error, and the Jacobian at the wrist centre: joints 4 to 6 pass
  through it, so there J_c = [[W_a, W_w], [A, 0]] (3 x 3 blocks: the axes of joints 1-3 and
  4-6, and the wrist centre's velocity per unit rate of joints 1-3);
- blocks: the adjugates of A and W_w (rows of cross products of their columns), their
  determinants, the rotation error's skew part and cosine;
- angle: the rotation error's angle over its sine (atan2; 1 for a small angle);
- right_hand_side: w = w_des + K error_w and the wrist centre's v_c = v + r x w (r from the
  wrist centre to the ee origin);
- solve_arm, solve_wrist: qdot_a = A^-1 v_c, qdot_w = W_w^-1 (w - W_a qdot_a), and a bound on
  |J^-1|_F that proves the damped least squares has no damping here;
- ratio, limits: the whole vector scaled into the velocity limits.

Where the bound does not hold (near a singularity, an exactly singular block, a rotation error
of half a turn), a `PortSwitch` selects the Python controller's own command instead: only
there does its SVD run. (The switch's selector is an `InputPortIndex`, which no C++ system
makes from a vector: a small Python system turns the chain's flag into it at every sample.)

The bound: J = T J_c with T = [[I, 0], [-[r]x, I]], so |J^-1|_F <= |T^-1|_2 |J_c^-1|_F <=
(1 + |r|) |J_c^-1|_F, and J_c^-1 = [[0, M], [N, P]] with M = A^-1, N = W_w^-1 and
P = -N W_a M (W_a's columns z_1, z_2, z_2 make P two outer products). sigma_min(J) =
1 / |J^-1|_2 >= 1 / |J^-1|_F: a bound within 1 / singular_threshold means sigma_min is at
least the threshold, where the damping is zero and the answer is J^-1 V.

The hold's first value: the Python controller computes its command in an initialization event.
A second switch passes the chain's live value until the hold has sampled once (a one-shot hold
of that switch's selector), so the plant's first step and anything read at initialization see
the same command as with the Python controller.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.symbolic import Variable, atan2, cos, if_then_else, logical_and, sin, sqrt
from pydrake.symbolic import abs as symbolic_abs
from pydrake.symbolic import max as symbolic_max
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPortIndex, LeafSystem
from pydrake.systems.primitives import (
    ConstantValueSource,
    Demultiplexer,
    Multiplexer,
    PortSwitch,
    SymbolicVectorSystem,
    ZeroOrderHold,
)

from anno_drake.arm import kinematics
from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT, NUM_JOINTS
from anno_drake.systems.jacobian_controller import (
    DEFAULT_GAIN,
    JacobianControllerConfig,
    JacobianVelocityController,
)

# Below this sine of the rotation error its skew part is the rotation vector itself (as in
# `JacobianVelocityController`); with a negative cosine there, half a turn, the Python path.
SMALL_ANGLE_SINE = 1e-12
# A block whose determinant is smaller than this (m^2 for A, 1 for W_w) takes the Python path
# (its bound would fail anyway; this keeps the chain's divisions away from zero).
SMALLEST_DETERMINANT = 1e-30
# The one-shot hold of the output switch's selector: any period longer than a run will do.
FIRST_SAMPLE_HOLD_PERIOD = 1e6


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class _Stage:
    """One SymbolicVectorSystem of the chain: its input variables by name, its outputs
    (name -> expression) in order."""

    def __init__(self, name, input_names):
        self.name = name
        self.input_names = list(input_names)
        self.variables = {name: Variable(name) for name in self.input_names}
        self.outputs = {}

    def __getitem__(self, name):
        return self.variables[name]

    def Pass(self, *names):
        for name in names:
            self.outputs[name] = self.variables[name]

    def System(self) -> SymbolicVectorSystem:
        return SymbolicVectorSystem(
            input=np.array([self.variables[name] for name in self.input_names]),
            output=np.array(list(self.outputs.values())),
        )


def _names(prefix, count):
    return [f"{prefix}{index}" for index in range(count)]


def _Stages(gain: float, velocity_limit, singular_threshold: float, with_pose: bool):
    """The chain's stages, in order (each one's input is the previous one's output)."""
    stages = []

    def Next(name, *passed):
        stage = _Stage(name, stages[-1].outputs)
        stage.Pass(*passed)
        stages.append(stage)
        return stage

    V = _names("V", 6)
    X = _names("X", 3)
    adjugates = [f"adj{block}{row}{column}" for block in "AW" for row in range(3)
                 for column in range(3)]

    # trig: cos and sin of the joints (of theta23 too) and of the desired pose's angles.
    trig = _Stage("trig", V + (_names("X", 6) if with_pose else [])
                  + _names("state", 2 * NUM_JOINTS))
    stages.append(trig)
    trig.Pass(*V)
    for joint in range(NUM_JOINTS):
        trig.outputs[f"c{joint}"] = cos(trig[f"state{joint}"])
        trig.outputs[f"s{joint}"] = sin(trig[f"state{joint}"])
    # theta23 = q2 + q3 + pi/2
    trig.outputs["c23"] = -sin(trig["state1"] + trig["state2"])
    trig.outputs["s23"] = cos(trig["state1"] + trig["state2"])
    if with_pose:
        trig.Pass(*X)
        for angle, name in zip(range(3, 6), ("roll", "pitch", "yaw")):
            trig.outputs[f"c_{name}"] = cos(trig[f"X{angle}"])
            trig.outputs[f"s_{name}"] = sin(trig[f"X{angle}"])

    # arm: the wrist centre, R_36's columns, the desired rotation.
    stage = Next("arm", *V, "c0", "s0", "c23", "s23", "c3", "s3")
    c1, s1, c23, s23 = stage["c0"], stage["s0"], stage["c23"], stage["s23"]
    c2, s2 = -stage["s1"], stage["c1"]  # theta2 = q2 + pi/2
    stage.outputs["c2"], stage.outputs["s2"] = c2, s2
    reach = kinematics._A2 * c2 + kinematics._D4 * s23
    stage.outputs["reach"] = reach
    stage.outputs["wrist2"] = kinematics._H1 + kinematics._A2 * s2 - kinematics._D4 * c23
    wrist_columns = kinematics._wrist_columns(
        (stage["c3"], stage["s3"]), (stage["c4"], stage["s4"]), (stage["c5"], stage["s5"]))
    for column, name in enumerate("abe"):
        for row in range(3):
            stage.outputs[f"{name}{row}"] = wrist_columns[row][column]
    if with_pose:
        stage.Pass(*X)
        cr, sr = stage["c_roll"], stage["s_roll"]
        cp, sp = stage["c_pitch"], stage["s_pitch"]
        cy, sy = stage["c_yaw"], stage["s_yaw"]
        D = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
             (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
             (-sp, cp * sr, cp * cr))
        for row in range(3):
            for column in range(3):
                stage.outputs[f"D{row}{column}"] = D[row][column]

    # frame: R_06's columns (R_03 turns (a, b) by theta23 in the arm plane, then the plane by
    # theta1), the ee position, and the Jacobian's blocks at the wrist centre.
    stage = Next("frame", *V, "c0", "s0",
                 *([f"D{row}{column}" for row in range(3) for column in range(3)] + X
                   if with_pose else []))
    c1, s1, c23, s23 = stage["c0"], stage["s0"], stage["c23"], stage["s23"]
    c2, s2, reach = stage["c2"], stage["s2"], stage["reach"]
    wrist = (c1 * reach, s1 * reach, stage["wrist2"])
    columns = {}
    for name in "abe":
        columns[name] = [stage[f"{name}{row}"] for row in range(3)]
    axes = []
    for index in range(3):
        a, b, e = columns["a"][index], columns["b"][index], columns["e"][index]
        plane = c23 * a - s23 * b
        axes.append((c1 * plane + s1 * e, s1 * plane - c1 * e, s23 * a + c23 * b))
    x6, y6, z6 = axes
    for row in range(3):
        # the ee frame is DH frame 6 turned by Rx(-pi/2): its axes are x6, -z6, y6
        stage.outputs[f"R{row}0"] = x6[row]
        stage.outputs[f"R{row}1"] = -z6[row]
        stage.outputs[f"R{row}2"] = y6[row]
        stage.outputs[f"z6_{row}"] = z6[row]
        if with_pose:
            stage.outputs[f"e_p{row}"] = stage[f"X{row}"] - (wrist[row] + kinematics._D6 * z6[row])
    shoulder_axis = (s1, -c1, 0.0)  # joints 2 and 3
    elbow = (kinematics._A2 * c1 * c2, kinematics._A2 * s1 * c2,
             kinematics._H1 + kinematics._A2 * s2)
    A_columns = (_cross((0.0, 0.0, 1.0), (wrist[0], wrist[1], wrist[2] - kinematics._H1)),
                 _cross(shoulder_axis, (wrist[0], wrist[1], wrist[2] - kinematics._H1)),
                 _cross(shoulder_axis, [w - o for w, o in zip(wrist, elbow)]))
    c4, s4 = stage["c3"], stage["s3"]
    W_columns = ((c1 * s23, s1 * s23, -c23),
                 (c4 * s1 - s4 * c1 * c23, -c4 * c1 - s4 * s1 * c23, -s4 * s23))
    for column in range(3):
        for row in range(3):
            stage.outputs[f"A{row}{column}"] = A_columns[column][row]
    for column in range(2):
        for row in range(3):
            stage.outputs[f"W{row}{column}"] = W_columns[column][row]

    # blocks: the adjugates (rows: cross products of the columns), the determinants, the
    # rotation error's skew part and cosine, r.
    position_error = [f"e_p{row}" for row in range(3)] if with_pose else []
    stage = Next("blocks", *V, "c0", "s0", *position_error)
    for row in range(3):
        stage.variables[f"W{row}2"] = stage[f"z6_{row}"]
    for block in "AW":
        columns = [[stage[f"{block}{row}{column}"] for row in range(3)] for column in range(3)]
        rows = (_cross(columns[1], columns[2]), _cross(columns[2], columns[0]),
                _cross(columns[0], columns[1]))
        for row in range(3):
            for column in range(3):
                stage.outputs[f"adj{block}{row}{column}"] = rows[row][column]
        stage.outputs[f"det{block}"] = _dot(columns[0], rows[0])
    for row in range(3):
        stage.outputs[f"r{row}"] = kinematics._D6 * stage[f"z6_{row}"]
    if with_pose:
        a = [[stage[f"R{row}{column}"] for column in range(3)] for row in range(3)]
        d = [[stage[f"D{row}{column}"] for column in range(3)] for row in range(3)]
        # R_error = R_desired R^T, entry (i, j) = d_i . a_j.
        stage.outputs["skew0"] = 0.5 * (_dot(d[2], a[1]) - _dot(d[1], a[2]))
        stage.outputs["skew1"] = 0.5 * (_dot(d[0], a[2]) - _dot(d[2], a[0]))
        stage.outputs["skew2"] = 0.5 * (_dot(d[1], a[0]) - _dot(d[0], a[1]))
        stage.outputs["cosine"] = 0.5 * (_dot(d[0], a[0]) + _dot(d[1], a[1])
                                         + _dot(d[2], a[2]) - 1.0)

    # angle: the rotation error's angle over its sine (1 for a small angle), half a turn.
    kept = [*V, "c0", "s0", *adjugates, "detA", "detW", "r0", "r1", "r2"]
    if with_pose:
        stage = Next("angle", *kept, "skew0", "skew1", "skew2", *position_error)
        skew = [stage[f"skew{axis}"] for axis in range(3)]
        cosine = stage["cosine"]
        sine = sqrt(skew[0] ** 2 + skew[1] ** 2 + skew[2] ** 2)
        small = sine < SMALL_ANGLE_SINE
        stage.outputs["scale"] = if_then_else(
            small, 1.0, atan2(sine, cosine) / if_then_else(small, 1.0, sine))
        stage.outputs["half_turn"] = if_then_else(logical_and(small, cosine <= 0), 1.0, 0.0)

    # right_hand_side: w = V_w + K error_w and the wrist centre's v_c = v + r x w.
    stage = Next("right_hand_side", "c0", "s0", *adjugates, "detA", "detW")
    if with_pose:
        stage.Pass("half_turn")
    else:
        stage.outputs["half_turn"] = 0.0 * stage["c0"]
    w = [stage[f"V{axis}"] for axis in range(3)]
    v = [stage[f"V{axis + 3}"] for axis in range(3)]
    if with_pose:
        scale = stage["scale"]
        w = [w[axis] + gain * (scale * stage[f"skew{axis}"]) for axis in range(3)]
        v = [v[axis] + gain * stage[f"e_p{axis}"] for axis in range(3)]
    r_cross_w = _cross([stage[f"r{axis}"] for axis in range(3)], w)
    for axis in range(3):
        stage.outputs[f"w{axis}"] = w[axis]
        stage.outputs[f"v_c{axis}"] = v[axis] + r_cross_w[axis]

    # solve_arm: qdot_a = A^-1 v_c, and A's parts of the bound.
    W_adjugate = [name for name in adjugates if name.startswith("adjW")]
    stage = Next("solve_arm", "c0", "s0", "half_turn", "w0", "w1", "w2", *W_adjugate, "detW")
    regular = symbolic_abs(stage["detA"]) > SMALLEST_DETERMINANT
    safe = if_then_else(regular, stage["detA"], 1.0)
    adjugate = [[stage[f"adjA{row}{column}"] for column in range(3)] for row in range(3)]
    v_centre = [stage[f"v_c{axis}"] for axis in range(3)]
    for row in range(3):
        stage.outputs[f"qdot{row}"] = _dot(adjugate[row], v_centre) / safe
    m_12 = [adjugate[1][column] + adjugate[2][column] for column in range(3)]
    stage.outputs["A_squared"] = sum(entry**2 for row in adjugate for entry in row)
    stage.outputs["m_0m_0"] = _dot(adjugate[0], adjugate[0])
    stage.outputs["m_12m_12"] = _dot(m_12, m_12)
    stage.outputs["m_0m_12"] = _dot(adjugate[0], m_12)
    stage.outputs["A_inverse_squared"] = 1.0 / safe**2
    stage.outputs["A_regular"] = if_then_else(regular, 1.0, 0.0)

    # solve_wrist: qdot_w = W_w^-1 (w - W_a qdot_a), and the bound.
    stage = Next("solve_wrist", "qdot0", "qdot1", "qdot2")
    c1, s1 = stage["c0"], stage["s0"]
    regular = symbolic_abs(stage["detW"]) > SMALLEST_DETERMINANT
    safe = if_then_else(regular, stage["detW"], 1.0)
    adjugate = [[stage[f"adjW{row}{column}"] for column in range(3)] for row in range(3)]
    # W_a qdot_a: joint 1 turns about z, joints 2 and 3 about (s1, -c1, 0).
    shoulder_rate = stage["qdot1"] + stage["qdot2"]
    w_wrist = (stage["w0"] - s1 * shoulder_rate, stage["w1"] + c1 * shoulder_rate,
               stage["w2"] - stage["qdot0"])
    for row in range(3):
        stage.outputs[f"qdot{row + 3}"] = _dot(adjugate[row], w_wrist) / safe
    # |J_c^-1|_F^2 = |M|_F^2 + |N|_F^2 + |P|_F^2, with P = -(N z_1) m_0^T - (N z_2) m_12^T
    # (m_0 and m_12 = m_1 + m_2 the rows of M, z_1 and z_2 the axes of joints 1 and 2-3);
    # everything from the adjugates, the determinants divided out at the end.
    a = [adjugate[row][2] for row in range(3)]  # (adj(W) z_1)
    b = [s1 * adjugate[row][0] - c1 * adjugate[row][1] for row in range(3)]  # (adj(W) z_2)
    P_squared = (_dot(a, a) * stage["m_0m_0"] + _dot(b, b) * stage["m_12m_12"]
                 + 2.0 * _dot(a, b) * stage["m_0m_12"])
    W_squared = sum(entry**2 for row in adjugate for entry in row)
    W_inverse_squared = 1.0 / safe**2
    A_inverse_squared = stage["A_inverse_squared"]
    bound = (1.0 + kinematics._D6) ** 2 * (
        stage["A_squared"] * A_inverse_squared + W_squared * W_inverse_squared
        + P_squared * A_inverse_squared * W_inverse_squared)
    proven = logical_and(regular, stage["A_regular"] > 0.5, bound <= singular_threshold**-2,
                         stage["half_turn"] < 0.5)
    stage.outputs["closed_form"] = if_then_else(proven, 1.0, 0.0)

    # ratio: the largest speed over its limit.
    qdot_names = _names("qdot", NUM_JOINTS)
    stage = Next("ratio", *qdot_names, "closed_form")
    ratio = symbolic_abs(stage["qdot0"]) / float(velocity_limit[0])
    for joint in range(1, NUM_JOINTS):
        ratio = symbolic_max(ratio, symbolic_abs(stage[f"qdot{joint}"])
                             / float(velocity_limit[joint]))
    stage.outputs["ratio"] = ratio

    # limits: the whole vector scaled into the velocity limits (direction kept).
    stage = Next("limits", "closed_form")
    stage.outputs = {**{f"command{joint}": if_then_else(
        stage["ratio"] > 1.0, stage[f"qdot{joint}"] / stage["ratio"], stage[f"qdot{joint}"])
        for joint in range(NUM_JOINTS)}, **stage.outputs}
    return stages


class _DampedCommand(LeafSystem):
    """The Python controller's command, computed only when the switch selects it."""

    def __init__(self, controller: JacobianVelocityController, with_pose: bool):
        super().__init__()
        self._controller = controller
        self._V_port = self.DeclareVectorInputPort("V_WE_desired", 6)
        self._X_port = self.DeclareVectorInputPort("X_WE_desired", 6) if with_pose else None
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
        self.DeclareVectorOutputPort("velocity_command", NUM_JOINTS, self._CalcCommand)

    def _CalcCommand(self, context, output) -> None:
        pose = self._X_port.Eval(context) if self._X_port is not None else None
        output.SetFromVector(self._controller.CalcVelocityCommand(
            self._state_port.Eval(context)[:NUM_JOINTS], self._V_port.Eval(context), pose))


class _PathSelector(LeafSystem):
    """The switch's selector from the chain's flag: the closed form where it proved itself."""

    def __init__(self, closed_form: InputPortIndex, damped: InputPortIndex):
        super().__init__()
        self._flag_port = self.DeclareVectorInputPort("closed_form", 1)
        self._closed_form, self._damped = closed_form, damped
        self.DeclareAbstractOutputPort("selector", lambda: AbstractValue.Make(closed_form),
                                       self._CalcSelector)

    def _CalcSelector(self, context, output) -> None:
        flag = self._flag_port.Eval(context)[0]
        output.set_value(self._closed_form if flag > 0.5 else self._damped)


def MakeCppJacobianVelocityController(
    gain: float = DEFAULT_GAIN,
    velocity_limit=HARDWARE_VELOCITY_LIMIT,
    config: JacobianControllerConfig | None = None,
) -> Diagram:
    """The built-in controller's law as Drake's C++ systems (see the module's docstring).

    Same ports as `JacobianVelocityController`: inputs `V_WE_desired`, `X_WE_desired` (only
    when `gain > 0`), `arm_state`; output `velocity_command`, held between samples.

    Args:
        gain: K (1/s), the feedback on the pose error; 0 is open loop.
        velocity_limit: per-joint speed limits (rad/s).
        config: the sampling period and the damping near singularities (default
            `JacobianControllerConfig()`).

    Raises:
        ValueError: as `JacobianVelocityController`, naming the bad argument.
    """
    config = JacobianControllerConfig() if config is None else config
    # (the Python controller checks the arguments, and is the path near singularities)
    python = JacobianVelocityController(gain=gain, velocity_limit=velocity_limit, config=config)
    limit = np.asarray(velocity_limit, dtype=float).tolist()
    with_pose = gain > 0
    builder = DiagramBuilder()
    sizes = [6, 6, 2 * NUM_JOINTS] if with_pose else [6, 2 * NUM_JOINTS]
    inputs = builder.AddNamedSystem("inputs", Multiplexer(sizes))
    stages = _Stages(float(gain), limit, config.singular_threshold, with_pose)
    upstream = inputs.get_output_port()
    for stage in stages:
        system = builder.AddNamedSystem(stage.name, stage.System())
        builder.Connect(upstream, system.get_input_port())
        upstream = system.get_output_port()
    split = builder.AddNamedSystem("split", Demultiplexer([NUM_JOINTS, 1]))
    builder.Connect(upstream, split.get_input_port())
    damped = builder.AddNamedSystem("damped", _DampedCommand(python, with_pose))
    switch = builder.AddNamedSystem("switch", PortSwitch(NUM_JOINTS))
    closed_form_input = switch.DeclareInputPort("closed_form")
    damped_input = switch.DeclareInputPort("damped")
    builder.Connect(split.get_output_port(0), closed_form_input)
    builder.Connect(damped.GetOutputPort("velocity_command"), damped_input)
    selector = builder.AddNamedSystem(
        "path", _PathSelector(closed_form_input.get_index(), damped_input.get_index()))
    builder.Connect(split.get_output_port(1), selector.get_input_port())
    builder.Connect(selector.get_output_port(), switch.get_port_selector_input_port())
    hold = builder.AddNamedSystem("hold", ZeroOrderHold(config.period, NUM_JOINTS))
    builder.Connect(switch.get_output_port(), hold.get_input_port())
    # Before the hold's first sample the output is the live command (the Python controller's
    # initialization event), after it the held one.
    output = builder.AddNamedSystem("first_sample", PortSwitch(NUM_JOINTS))
    live_input = output.DeclareInputPort("live")
    held_input = output.DeclareInputPort("held")
    builder.Connect(switch.get_output_port(), live_input)
    builder.Connect(hold.get_output_port(), held_input)
    sampled = builder.AddNamedSystem(
        "sampled", ZeroOrderHold(FIRST_SAMPLE_HOLD_PERIOD,
                                 AbstractValue.Make(live_input.get_index())))
    held = builder.AddNamedSystem(
        "held_index", ConstantValueSource(AbstractValue.Make(held_input.get_index())))
    builder.Connect(held.get_output_port(), sampled.get_input_port())
    builder.Connect(sampled.get_output_port(), output.get_port_selector_input_port())

    builder.ExportInput(inputs.get_input_port(0), "V_WE_desired")
    if with_pose:
        builder.ExportInput(inputs.get_input_port(1), "X_WE_desired")
    builder.ExportInput(inputs.get_input_port(len(sizes) - 1), "arm_state")
    builder.ConnectInput("V_WE_desired", damped.GetInputPort("V_WE_desired"))
    if with_pose:
        builder.ConnectInput("X_WE_desired", damped.GetInputPort("X_WE_desired"))
    builder.ConnectInput("arm_state", damped.GetInputPort("arm_state"))
    builder.ExportOutput(output.get_output_port(), "velocity_command")
    diagram = builder.Build()
    diagram.set_name("jacobian_controller")
    return diagram
