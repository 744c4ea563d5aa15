"""A surface given by an expression φ(x, y, z) [m] of the world coordinates (Eq. 2).

The expression is read with Python's ``ast`` parser into a SymPy expression, node by node
from a fixed set (numbers, x, y, z, named ``parameters``, ``pi``, ``e``, + - * / ** and
the functions of :data:`FUNCTIONS`): nothing is ever evaluated as code. ∇φ and ∇²φ are
derived symbolically (``sympy.diff``); the ten outputs φ, ∇φ, ∇²φ share their common
subexpressions (``sympy.cse``) in one straight-line program of :data:`layout.OP_* <vsc_force
.kernels.layout>` operations, which both the numpy path (:meth:`Implicit.terms`) and the
compiled kernel (``primitives.implicit_terms``) run. φ > 0 inside the material, as for
every surface; the motion keys map p to x = c + Rᵀ(p - c - d) before φ.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...exceptions import InvalidSurface
from ...kernels import layout
from ...validation import real, vector
from ..surfaces import Surface

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "atan", "sinh", "cosh")
"""The functions an expression may call (each C^∞ where it is defined)."""
_SYMBOLS = ("x", "y", "z")
_UNARY = {"sin": layout.OP_SIN, "cos": layout.OP_COS, "tan": layout.OP_TAN,
          "exp": layout.OP_EXP, "log": layout.OP_LOG, "tanh": layout.OP_TANH,
          "atan": layout.OP_ATAN, "sinh": layout.OP_SINH, "cosh": layout.OP_COSH}
_NUMPY = {layout.OP_SIN: np.sin, layout.OP_COS: np.cos, layout.OP_TAN: np.tan,
          layout.OP_EXP: np.exp, layout.OP_LOG: np.log, layout.OP_SQRT: np.sqrt,
          layout.OP_TANH: np.tanh, layout.OP_ATAN: np.arctan, layout.OP_SINH: np.sinh,
          layout.OP_COSH: np.cosh}


def _sympy():
    try:
        import sympy
    except ImportError:  # pragma: no cover - the freeform extra
        raise InvalidSurface("implicit surfaces need sympy: pip install 'vsc-force[freeform]'"
                             ) from None
    return sympy


def parse(text: str, parameters: Mapping[str, float] | None = None):
    """The SymPy expression of ``text`` (see the module docstring), without eval.

    Raises:
        InvalidSurface: Not a string, a syntax error (with its column), an unknown symbol
            or function (with the valid ones), or a construct outside the grammar.
    """
    sp = _sympy()
    if not isinstance(text, str) or not text.strip():
        raise InvalidSurface(f"implicit: expression must be a non-empty string, got {text!r}")
    params = dict(parameters or {})
    for name, value in params.items():
        if not isinstance(name, str) or not name.isidentifier() or name in (
                *_SYMBOLS, *FUNCTIONS, "pi", "e"):
            raise InvalidSurface(f"implicit: parameter name {name!r} must be an identifier "
                                 f"other than {[*_SYMBOLS, 'pi', 'e', *FUNCTIONS]}")
        params[name] = real(value, f"implicit: parameters.{name}", error=InvalidSurface)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise InvalidSurface(f"implicit: expression {text!r} has a syntax error at column "
                             f"{err.offset}: {err.msg}") from None
    names = {s: sp.Symbol(s, real=True) for s in _SYMBOLS}
    known = [*_SYMBOLS, *sorted(params), "pi", "e"]
    binary = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
              ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
              ast.Pow: lambda a, b: a**b}

    def build(node):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return sp.Float(node.value) if isinstance(node.value, float) else sp.Integer(
                node.value)
        if isinstance(node, ast.Name):
            if node.id in names:
                return names[node.id]
            if node.id in params:
                return sp.Float(params[node.id])
            if node.id in ("pi", "e"):
                return sp.pi if node.id == "pi" else sp.E
            raise InvalidSurface(f"implicit: unknown symbol {node.id!r} in {text!r}; the "
                                 f"symbols are {known} (give others in 'parameters')")
        if isinstance(node, ast.BinOp) and type(node.op) in binary:
            return binary[type(node.op)](build(node.left), build(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            value = build(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            if node.func.id not in FUNCTIONS:
                raise InvalidSurface(f"implicit: unknown function {node.func.id!r} in "
                                     f"{text!r}; the functions are {list(FUNCTIONS)}")
            if len(node.args) != 1 or node.keywords:
                raise InvalidSurface(f"implicit: {node.func.id}() takes one argument, in "
                                     f"{text!r}")
            fn = sp.atan if node.func.id == "atan" else getattr(sp, node.func.id)
            return fn(build(node.args[0]))
        raise InvalidSurface(f"implicit: {ast.unparse(node)!r} is not allowed in an "
                             f"expression ({text!r}); use numbers, {known}, + - * / ** and "
                             f"{list(FUNCTIONS)}")

    expr = build(tree)
    if not expr.free_symbols & set(names.values()):
        raise InvalidSurface(f"implicit: expression {text!r} does not depend on x, y or z")
    return expr


class Program:
    """The straight-line program of φ, ∇φ and ∇²φ (the kernel's ``data``).

    Attributes:
        ops: (n_ops x 4) float array of (code, destination, a, b).
        outputs: The 10 registers of φ, ∇φ (3), ∇²φ (xx, xy, xz, yy, yz, zz).
        n_regs: Registers (0-2 hold x, y, z).
    """

    def __init__(self, expr):
        sp = _sympy()
        x, y, z = (sp.Symbol(s, real=True) for s in _SYMBOLS)
        grad = [sp.diff(expr, s) for s in (x, y, z)]
        hess = [sp.diff(grad[i], s) for i, s in ((0, x), (0, y), (0, z), (1, y), (1, z),
                                                  (2, z))]
        subs, reduced = sp.cse([expr, *grad, *hess])
        self._sp = sp
        self._regs = {x: 0, y: 1, z: 2}
        self._consts: dict[float, int] = {}
        self._ops: list[tuple[float, float, float, float]] = []
        self.n_regs = 3
        for sym, sub in subs:
            self._regs[sym] = self._emit(sub)
        self.outputs = [self._emit(e) for e in reduced]
        self.ops = np.array(self._ops, dtype=float).reshape(-1, 4)

    def _new(self) -> int:
        self.n_regs += 1
        return self.n_regs - 1

    def _op(self, code: int, a: float, b: float = 0.0) -> int:
        dst = self._new()
        self._ops.append((float(code), float(dst), float(a), float(b)))
        return dst

    def _const(self, value: float) -> int:
        if value not in self._consts:
            self._consts[value] = self._op(layout.OP_CONST, value)
        return self._consts[value]

    def _emit(self, e) -> int:
        sp = self._sp
        if e in self._regs:
            return self._regs[e]
        if e.is_Number or e.is_NumberSymbol:
            return self._const(float(e))
        if e.is_Add or e.is_Mul:
            code = layout.OP_ADD if e.is_Add else layout.OP_MUL
            args = [self._emit(a) for a in e.args]
            acc = args[0]
            for a in args[1:]:
                acc = self._op(code, acc, a)
            return acc
        if e.is_Pow:
            base, exponent = e.args
            if exponent == sp.Rational(1, 2):
                return self._op(layout.OP_SQRT, self._emit(base))
            if exponent == -1:
                return self._op(layout.OP_POW, self._emit(base), self._const(-1.0))
            if exponent == 2:
                b = self._emit(base)
                return self._op(layout.OP_MUL, b, b)
            return self._op(layout.OP_POW, self._emit(base), self._emit(exponent))
        name = type(e).__name__
        if name in _UNARY:
            return self._op(_UNARY[name], self._emit(e.args[0]))
        if name == "exp":
            return self._op(layout.OP_EXP, self._emit(e.args[0]))
        raise InvalidSurface(f"implicit: cannot compile the term {e} ({name})")

    def data(self) -> np.ndarray:
        """[n_ops, n_regs, outputs (10), ops (4 per op), scratch (n_regs)]."""
        return np.concatenate([[len(self.ops), self.n_regs], self.outputs, self.ops.ravel(),
                               np.zeros(self.n_regs)])

    def run(self, x: np.ndarray) -> np.ndarray:
        """The ten outputs at the point x (numpy; a domain error gives NaN)."""
        reg = np.zeros(self.n_regs)
        reg[:3] = x
        with np.errstate(all="ignore"):
            for code, dst, a, b in self.ops:
                c, d = int(code), int(dst)
                if c == layout.OP_CONST:
                    reg[d] = a
                elif c == layout.OP_ADD:
                    reg[d] = reg[int(a)] + reg[int(b)]
                elif c == layout.OP_MUL:
                    reg[d] = reg[int(a)] * reg[int(b)]
                elif c == layout.OP_POW:
                    reg[d] = np.power(reg[int(a)], reg[int(b)])
                elif c == layout.OP_NEG:
                    reg[d] = -reg[int(a)]
                else:
                    reg[d] = _NUMPY[c](reg[int(a)])
        return reg[self.outputs]


@dataclass(frozen=True, eq=False)
class Implicit(Surface):
    """φ(p) = f(x) with x = A p + b, f an expression in x, y, z (module docstring).

    Attributes:
        expression: The expression's text.
        parameters: Named constants the expression uses.
        transform: (A (3 x 3), b (3)): the motion keys' inverse rigid map (identity).
        center: The point a tilt turns about [m].
    """

    expression: str
    parameters: dict
    center: np.ndarray
    kind = "implicit"

    def __init__(self, expression: str, parameters: Mapping[str, float] | None = None,
                 center: Sequence[float] = (0.0, 0.0, 0.0),
                 transform: tuple[np.ndarray, np.ndarray] | None = None):
        expr = parse(expression, parameters)
        A, b = transform if transform is not None else (np.eye(3), np.zeros(3))
        c = vector(center, "implicit: center [m]", 3, error=InvalidSurface)
        for name, value in (("expression", expression), ("parameters", dict(parameters or {})),
                            ("center", c), ("_A", np.asarray(A, float)),
                            ("_b", np.asarray(b, float)), ("_program", Program(expr)),
                            ("_expr", expr)):
            object.__setattr__(self, name, value)

    def _outputs(self, p) -> np.ndarray:
        return self._program.run(self._A @ np.asarray(p, dtype=float) + self._b)

    def value(self, p):
        """φ = f(A p + b)."""
        return float(self._outputs(p)[0])

    def gradient(self, p):
        """∇φ = Aᵀ ∇f."""
        return self._A.T @ self._outputs(p)[1:4]

    def hessian(self, p):
        """∇²φ = Aᵀ ∇²f A."""
        h = self._outputs(p)[4:]
        H = np.array([[h[0], h[1], h[2]], [h[1], h[3], h[4]], [h[2], h[4], h[5]]])
        return self._A.T @ H @ self._A

    def terms(self, p, pdot):
        """(φ, ∇φ, ∇²φ ṗ) from one run of the program."""
        out = self._outputs(p)
        h = out[4:]
        H = np.array([[h[0], h[1], h[2]], [h[1], h[3], h[4]], [h[2], h[4], h[5]]])
        return float(out[0]), self._A.T @ out[1:4], self._A.T @ (H @ (self._A @ pdot))

    def kernel_record(self):
        """[A (row-major), b, (unused), data offset]; data: the program."""
        return layout.KernelRecord(layout.SURF_IMPLICIT, (*self._A.ravel(), *self._b),
                                   data=self._program.data())

    def spec(self):
        """Scenario table (a moved surface keeps its motion as ``transform``)."""
        out = {"kind": "implicit", "expression": self.expression,
               "center": self.center.tolist()}
        if self.parameters:
            out["parameters"] = dict(self.parameters)
        if not (np.array_equal(self._A, np.eye(3)) and not np.any(self._b)):
            out["transform"] = [self._A.tolist(), self._b.tolist()]
        return out

    @property
    def reference_point(self):
        """The ``center`` key."""
        return self.center.copy()

    def moved(self, rotation, translation):
        """φ'(p) = φ(c + Rᵀ(p - c - d)): A' = A Rᵀ, b' = A (c - Rᵀ(c + d)) + b."""
        c = self.center
        Rt = np.asarray(rotation).T
        return Implicit(self.expression, self.parameters, c + translation,
                        (self._A @ Rt, self._A @ (c - Rt @ (c + translation)) + self._b))


def implicit(expression: str, parameters: Mapping[str, float] | None = None,
             center: Sequence[float] = (0.0, 0.0, 0.0), transform=None) -> Implicit:
    """The scenario table's builder (``transform`` = [A, b] as :meth:`Implicit.spec`)."""
    if transform is not None:
        try:
            A, b = np.array(transform[0], float), np.array(transform[1], float)
        except (TypeError, ValueError, IndexError):
            A, b = np.zeros(0), np.zeros(0)
        if A.shape != (3, 3) or b.shape != (3,) or not np.all(np.isfinite(A)):
            raise InvalidSurface("implicit: transform must be [A (3 x 3), b (3)], got "
                                 f"{transform!r}")
        transform = (A, b)
    return Implicit(expression, parameters, center, transform)


KEYS = ("expression", "parameters", "center", "transform")
REQUIRED = ("expression",)
