"""From a flat Modelica DAE to the numerical functions the FMU runtime needs, with CasADi.

The model is read as residuals F(xdot, x, z, u, p, t) = 0. Algebraics defined by an
equation of the form ``z = expr`` (expr free of z) are solved symbolically and substituted,
so that Newton's method in the FMU only sees the states' derivatives and the algebraics left
implicit (zr). The functions built (see runtime/model.h):

- ``init(v, x, u, p, t)``: residuals and initial equations for v = [xdot; zr; x_free],
- ``algebraic(v, x, u, p, t)``: the residuals for v = [xdot; zr] at fixed states, and their
  Jacobians in v and in x (from which the runtime assembles its Newton iteration matrices),
- ``stage_residual(W, x0, u, du, p, t0, h)``: Radau IIA stage equations over one step, the
  inputs a first-order hold u + du (t - t0) from their value u at the step's start t0 (du = 0:
  held inputs; the runtime sets du from fmi2SetRealInputDerivatives),
- ``outputs(xdot, x, zr, u, p, t)``: every algebraic variable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from cosim.toolchain.frontend import Constant, Equation, Expression, FlatModel, ModelicaError, Operation, Reference, Time

# Radau IIA, 3 stages: order 5, L-stable, stiffly accurate (last stage = end of step).
_S6 = math.sqrt(6.0)
RADAU_A = (
    ((88 - 7 * _S6) / 360, (296 - 169 * _S6) / 1800, (-2 + 3 * _S6) / 225),
    ((296 + 169 * _S6) / 1800, (88 + 7 * _S6) / 360, (-2 - 3 * _S6) / 225),
    ((16 - _S6) / 36, (16 + _S6) / 36, 1 / 9),
)
RADAU_C = ((4 - _S6) / 10, (4 + _S6) / 10, 1.0)
RADAU_B = RADAU_A[-1]
# Embedded error estimate (Hairer & Wanner, Solving ODEs II, Sect. IV.8, and their code RADAU5):
# err = (I - h gamma0 J)^-1 h (gamma0 f(x0) + sum_j d_j K_j), gamma0 = 1 / (the real eigenvalue
# of A^-1), in the stage derivatives K_j: d = gamma0 (e^T A), e = RADAU5's (dd1, dd2, dd3).
RADAU_GAMMA0 = (6 + 81 ** (1 / 3) - 9 ** (1 / 3)) / 30
_E = (-(13 + 7 * _S6) / 3, (-13 + 7 * _S6) / 3, -1 / 3)
RADAU_D = tuple(RADAU_GAMMA0 * sum(_E[i] * RADAU_A[i][j] for i in range(3)) for j in range(3))
# A's complex eigenvalues alpha +- i beta (RADAU5's, before it inverts them for A^-1).
RADAU_ALPHA = (12 - 81 ** (1 / 3) + 9 ** (1 / 3)) / 60
RADAU_BETA = (81 ** (1 / 3) + 9 ** (1 / 3)) * math.sqrt(3.0) / 60


def _eigenvector(eigenvalue: complex) -> tuple[complex, ...]:
    """The eigenvector of RADAU_A for ``eigenvalue``, third component 1: the cross product of
    the first two rows of A - eigenvalue I (their common null vector)."""
    a, b = ([RADAU_A[i][j] - (eigenvalue if i == j else 0.0) for j in range(3)] for i in range(2))
    e = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    return tuple(x / e[2] for x in e)


def _inverse(m: tuple[tuple[float, ...], ...]) -> tuple[tuple[float, ...], ...]:
    """Inverse of a 3 x 3 matrix by its adjugate."""
    cofactor = [[m[(j + 1) % 3][(i + 1) % 3] * m[(j + 2) % 3][(i + 2) % 3]
                 - m[(j + 1) % 3][(i + 2) % 3] * m[(j + 2) % 3][(i + 1) % 3] for j in range(3)] for i in range(3)]
    determinant = sum(m[0][k] * cofactor[k][0] for k in range(3))
    return tuple(tuple(c / determinant for c in row) for row in cofactor)


# RADAU5's transformation of the stage system (Hairer & Wanner, Solving ODEs II, Sect. IV.8):
# T^-1 A T = [[gamma0, 0, 0], [0, alpha, beta], [0, -beta, alpha]], T = [t1, Re e, Im e] with
# A t1 = gamma0 t1 and A e = (alpha + i beta) e (RADAU5's T up to the scale of t1), so that the
# simplified Newton step needs one real and one complex m x m factorisation (runtime/radau_linear.c).
_T1, _TE = _eigenvector(RADAU_GAMMA0), _eigenvector(complex(RADAU_ALPHA, RADAU_BETA))
RADAU_T = tuple((_T1[i].real, _TE[i].real, _TE[i].imag) for i in range(3))
RADAU_T_INVERSE = _inverse(RADAU_T)

_BINARY = {
    "add": lambda a, b: a + b, "subtract": lambda a, b: a - b, "multiply": lambda a, b: a * b,
    "divide": lambda a, b: a / b, "power": lambda a, b: a ** b,
    "greater": lambda a, b: a > b, "greater_equal": lambda a, b: a >= b,
    "less": lambda a, b: a < b, "less_equal": lambda a, b: a <= b,
    "equal": lambda a, b: a == b, "not_equal": lambda a, b: a != b,
    "and": ca.logic_and, "or": ca.logic_or,
}
_FUNCTIONS = {
    "negate": lambda a: -a, "plus": lambda a: a, "not": ca.logic_not,
    "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "asin": ca.asin, "acos": ca.acos, "atan": ca.atan,
    "atan2": ca.atan2, "sinh": ca.sinh, "cosh": ca.cosh, "tanh": ca.tanh, "exp": ca.exp,
    "log": ca.log, "log10": ca.log10, "sqrt": ca.sqrt, "abs": ca.fabs, "sign": ca.sign,
    # min and max as selections, not CasADi's fmin/fmax: those are calls into libm in the generated
    # C, each spilling the live registers (a drive's stage residual makes 25 of them, a fifth of
    # its cost). The same values and derivatives, except at an exact tie (the left operand's
    # derivative, where fmin/fmax take half of each: both are valid for the iteration matrix) and
    # for a NaN in the right operand, which propagates instead of being ignored.
    "min": lambda a, b: ca.if_else(a <= b, a, b), "max": lambda a, b: ca.if_else(a >= b, a, b),
    "floor": ca.floor, "ceil": ca.ceil,
    "no_event": lambda a: a, "smooth": lambda order, a: a, "homotopy": lambda actual, simplified: actual,
    "if": ca.if_else,
}


@dataclass(frozen=True)
class ModelNumerics:
    """A model ready for code generation: variable partition, generated functions, metadata."""

    model: FlatModel
    states: tuple[int, ...]       # indices into model.variables, in storage order
    algebraics: tuple[int, ...]
    inputs: tuple[int, ...]
    parameters: tuple[int, ...]
    implicit: tuple[int, ...]     # positions in `algebraics` solved by Newton (zr)
    free_states: tuple[int, ...]  # positions in `states` computed at initialisation
    residual_origins: tuple[str, ...]
    feedthrough: dict[int, tuple[int, ...]]  # algebraic position -> input positions it depends on
    initial_feedthrough: dict[int, tuple[tuple[str, int], ...]]  # algebraic position -> the knowns it depends on
    # at initialisation: ("state" | "input" | "parameter", position), initial equations included
    init: ca.Function
    algebraic: ca.Function
    stage_residual: ca.Function
    outputs: ca.Function
    derivatives: ca.Function | None  # (x, u, p, t) -> (xdot, z); None if not affine (see discretize)


class _Symbols:
    def __init__(self, model: FlatModel):
        self.model = model
        self.states, self.algebraics = model.of_kind("state"), model.of_kind("algebraic")
        self.inputs, self.parameters = model.of_kind("input"), model.of_kind("parameter")
        self.xdot = ca.SX.sym("xdot", len(self.states))
        self.x = ca.SX.sym("x", len(self.states))
        self.z = ca.SX.sym("z", len(self.algebraics))
        self.u = ca.SX.sym("u", len(self.inputs))
        self.p = ca.SX.sym("p", len(self.parameters))
        self.t = ca.SX.sym("t")
        self.lookup = {}
        for vector, indices in ((self.x, self.states), (self.z, self.algebraics), (self.u, self.inputs), (self.p, self.parameters)):
            for position, index in enumerate(indices):
                self.lookup[index] = vector[position]
        self.derivative = {index: self.xdot[i] for i, index in enumerate(self.states)}

    def expression(self, tree: Expression, equation: Equation) -> ca.SX:
        if isinstance(tree, Constant):
            return ca.SX(tree.value)
        if isinstance(tree, Time):
            return self.t
        if isinstance(tree, Reference):
            if tree.derivative:
                if tree.variable not in self.derivative:
                    raise ModelicaError(self.model.source.with_name(equation.file), equation.line, None,
                                        f"der({self.model.variables[tree.variable].name}) of a variable that is not a state")
                return self.derivative[tree.variable]
            return self.lookup[tree.variable]
        operands = [self.expression(o, equation) for o in tree.operands]
        operation = _BINARY.get(tree.operator) if len(operands) == 2 else None
        operation = operation or _FUNCTIONS.get(tree.operator)
        if operation is None:
            raise ModelicaError(self.model.source.with_name(equation.file), equation.line, None,
                                f"'{tree.operator}' is not supported by cosim's Modelica compiler")
        return operation(*operands)


def _explicit_definition(symbols: _Symbols, equation: Equation) -> tuple[int, ca.SX] | None:
    """(algebraic position, expression) if the equation reads ``z = expr`` or ``expr = z``."""
    tree = equation.residual
    if not (isinstance(tree, Operation) and tree.operator == "subtract"):
        return None
    for side, other in ((0, 1), (1, 0)):
        ref = tree.operands[side]
        if isinstance(ref, Reference) and not ref.derivative and ref.variable in symbols.algebraics:
            position = symbols.algebraics.index(ref.variable)
            expression = symbols.expression(tree.operands[other], equation)
            if not ca.depends_on(expression, symbols.z[position]):
                return position, expression
    return None


def _solve_explicit(symbols: _Symbols, equations: tuple[Equation, ...]):
    """Splits equations into explicit definitions ``z = expr`` (chains resolved, a cycle keeps
    its members implicit) and residuals. Returns (resolved, implicit positions, residuals,
    a function substituting the resolved algebraics into an expression)."""
    definitions: dict[int, tuple[Equation, ca.SX]] = {}
    residuals: list[tuple[Equation, ca.SX]] = []
    for equation in equations:
        found = _explicit_definition(symbols, equation)
        if found and found[0] not in definitions:
            definitions[found[0]] = (equation, found[1])
        else:
            residuals.append((equation, symbols.expression(equation.residual, equation)))
    resolved: dict[int, ca.SX] = {}
    visiting: set[int] = set()

    def resolve(position: int) -> ca.SX | None:
        if position in resolved or position in visiting:
            return resolved.get(position)
        visiting.add(position)
        expression = definitions[position][1]
        for other in definitions:
            if other != position and ca.depends_on(expression, symbols.z[other]):
                value = resolve(other)
                if value is None:
                    visiting.discard(position)
                    return None
                expression = ca.substitute(expression, symbols.z[other], value)
        visiting.discard(position)
        resolved[position] = expression
        return expression

    for position in definitions:
        if resolve(position) is None:
            equation = definitions[position][0]
            residuals.append((equation, symbols.expression(equation.residual, equation)))
    implicit = [i for i in range(len(symbols.algebraics)) if i not in resolved]
    explicit = sorted(resolved)
    explicit_syms = ca.vertcat(*[symbols.z[i] for i in explicit]) if explicit else None
    explicit_values = ca.vertcat(*[resolved[i] for i in explicit]) if explicit else None

    def substituted(expression: ca.SX) -> ca.SX:
        return ca.substitute(expression, explicit_syms, explicit_values) if explicit else expression

    return resolved, implicit, residuals, substituted


def discretize(model: FlatModel) -> ModelNumerics:
    """Builds the init, algebraic, stage residual and outputs functions of ``model`` (see module docstring)."""
    symbols = _Symbols(model)
    nx = len(symbols.states)
    resolved, implicit, residual_pairs, substituted = _solve_explicit(symbols, model.equations)
    if len(residual_pairs) != nx + len(implicit):
        raise ModelicaError(model.source, None, None,
                            f"the model has {len(model.equations)} equations for {nx + len(symbols.algebraics)} unknowns "
                            f"({nx} states, {len(symbols.algebraics)} algebraic variables): it is not square")
    residual = ca.vertcat(*[substituted(r) for _, r in residual_pairs]) if residual_pairs else ca.SX(0, 1)
    zr = ca.vertcat(*[symbols.z[i] for i in implicit]) if implicit else ca.SX(0, 1)
    unknowns = ca.vertcat(symbols.xdot, zr)
    jacobian = ca.jacobian(residual, unknowns)
    if nx + len(implicit) and ca.sprank(jacobian.sparsity()) < nx + len(implicit):
        raise ModelicaError(model.source, None, None,
                            "the equations are structurally singular in the derivatives and algebraic variables "
                            "(a high-index DAE or a missing equation): cosim supports index-1 DAEs")
    args = [symbols.xdot, symbols.x, zr, symbols.u, symbols.p, symbols.t]
    residual_fn = ca.Function("F", args, [residual])

    # init: v = [xdot; zr; x_free]
    free = tuple(i for i, index in enumerate(symbols.states) if not model.variables[index].fixed)
    if len(free) != len(model.initial_equations):
        raise ModelicaError(model.source, None, None,
                            f"{len(free)} states have fixed = false but there are {len(model.initial_equations)} initial equations")
    x_free = ca.SX.sym("x_free", len(free))
    x_init = ca.vertcat(*[x_free[free.index(i)] if i in free else symbols.x[i] for i in range(nx)]) if nx else ca.SX(0, 1)
    initial = [substituted(symbols.expression(e.residual, e)) for e in model.initial_equations]
    init_residual = ca.vertcat(residual, *initial)
    v = ca.vertcat(symbols.xdot, zr, x_free)
    init_residual = ca.substitute(init_residual, symbols.x, x_init)
    init = ca.Function("model_init", [v, symbols.x, symbols.u, symbols.p, symbols.t],
                       [init_residual, ca.densify(ca.jacobian(init_residual, v))])

    # algebraic: consistent xdot and zr at given states (outputs after an input changes); with
    # dF/dx, the linearisation the runtime builds its stage iteration matrix and error filter from
    algebraic = ca.Function("model_algebraic", [unknowns, symbols.x, symbols.u, symbols.p, symbols.t],
                            [residual, ca.densify(jacobian), ca.densify(ca.jacobian(residual, symbols.x))])

    # stage: Radau IIA collocation equations
    s, nzr = len(RADAU_C), len(implicit)
    W = ca.SX.sym("W", s * (nx + nzr))
    x0, t0, h = ca.SX.sym("x0", nx), ca.SX.sym("t0"), ca.SX.sym("h")
    du = ca.SX.sym("du", len(symbols.inputs))
    K = [W[i * nx:(i + 1) * nx] for i in range(s)]
    Z = [W[s * nx + i * nzr:s * nx + (i + 1) * nzr] for i in range(s)]
    G = []
    for i in range(s):
        X = x0 + h * sum((RADAU_A[i][j] * K[j] for j in range(s)), ca.SX.zeros(nx))
        U = symbols.u + RADAU_C[i] * h * du
        G.append(residual_fn(K[i], X, Z[i], U, symbols.p, t0 + RADAU_C[i] * h))
    G = ca.vertcat(*G)
    stage_residual = ca.Function("model_stage_residual", [W, x0, symbols.u, du, symbols.p, t0, h], [G])

    # outputs: every algebraic
    z_all = ca.vertcat(*[substituted(resolved[i]) if i in resolved else symbols.z[i] for i in range(len(symbols.algebraics))]) \
        if symbols.algebraics else ca.SX(0, 1)
    outputs = ca.Function("model_outputs", args, [z_all])

    # derivatives: explicit xdot and z at given states, for integrating several models as one
    # ODE (cosim's monolithic reference); exact when the residuals are affine in [xdot; zr]
    if ca.depends_on(ca.jacobian(residual, unknowns), unknowns):
        derivatives = None
    else:
        solved = -ca.solve(ca.densify(jacobian), ca.substitute(residual, unknowns, ca.DM.zeros(unknowns.shape)))
        derivatives = ca.Function("model_derivatives", [symbols.x, symbols.u, symbols.p, symbols.t],
                                  [solved[:nx], ca.substitute(z_all, unknowns, solved)])

    # direct feedthrough (conservative through the implicit part)
    depends_implicitly = [j for j in range(len(symbols.inputs)) if ca.depends_on(residual, symbols.u[j])]
    feedthrough = {}
    for i in range(len(symbols.algebraics)):
        direct = [j for j in range(len(symbols.inputs)) if ca.depends_on(z_all[i], symbols.u[j])]
        through = ca.depends_on(z_all[i], unknowns) if unknowns.numel() else False
        feedthrough[i] = tuple(sorted(set(direct) | (set(depends_implicitly) if through else set())))

    # at initialisation the free states are unknowns of the initial equations too; the knowns
    # are the inputs, the parameters and the fixed states (FMI: initial = "exact")
    initial_unknowns = ca.vertcat(zr, x_free)
    z_init = ca.substitute(z_all, symbols.x, x_init)
    fixed = [i for i in range(nx) if i not in free]
    knowns = ([("state", i, symbols.x[i]) for i in fixed] + [("input", j, u) for j, u in enumerate(ca.vertsplit(symbols.u))]
              + [("parameter", k, p) for k, p in enumerate(ca.vertsplit(symbols.p))])
    implicit_knowns = {(kind, i) for kind, i, symbol in knowns if ca.depends_on(init_residual, symbol)}
    initial_feedthrough = {}
    for i in range(len(symbols.algebraics)):
        direct = {(kind, k) for kind, k, symbol in knowns if ca.depends_on(z_init[i], symbol)}
        through = ca.depends_on(z_init[i], initial_unknowns) if initial_unknowns.numel() else False
        initial_feedthrough[i] = tuple(sorted(direct | (implicit_knowns if through else set())))

    return ModelNumerics(
        model=model, states=tuple(symbols.states), algebraics=tuple(symbols.algebraics),
        inputs=tuple(symbols.inputs), parameters=tuple(symbols.parameters), implicit=tuple(implicit),
        free_states=free, residual_origins=tuple(eq.origin for eq, _ in residual_pairs),
        feedthrough=feedthrough, initial_feedthrough=initial_feedthrough, init=init, algebraic=algebraic, stage_residual=stage_residual, outputs=outputs,
        derivatives=derivatives,
    )
