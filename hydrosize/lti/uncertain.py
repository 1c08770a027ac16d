"""An uncertain plant over a parameter box: named parameters with intervals and
every plant coefficient an expression of them.

Tables 6.1/6.2's interval families are the special case where each free
coefficient is its own parameter (named ``b1, b0`` for the numerator and
``a1, a0`` for the denominator, as the thesis writes them). A physical family
such as P(s) = k a/(s(s + a)) is written with its own parameters::

    parameters: {k: [1, 10], a: [1, 10]}
    numerator: ["k*a"]
    denominator: [1, "a", 0]

Expressions take numbers, parameter names, ``+ - * /`` (division by a
constant expression only), ``**`` with a non-negative integer exponent, and
parentheses. A family whose coefficients are all affine in the parameters is
*affine*: the boundary of every template then lies on the images of the box's
edges (Fu 1990) and the closed-loop characteristic polynomials form a
polytope (the edge theorem applies), which ``hydrosize.qft.certify`` uses
for an exact verdict; other families get a worst-case search.
"""
from __future__ import annotations

import ast
import itertools
import operator
from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from hydrosize.lti.family import PlantFamily

__all__ = ["MAX_EXPRESSION_CHARS", "Expression", "ExpressionError", "UncertainPlant"]

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


# Longer expressions are refused (the parser recurses on their nesting).
MAX_EXPRESSION_CHARS = 400


class ExpressionError(ValueError):
    """An expression outside the grammar, or naming an unknown parameter."""


def _degree(node, name=None) -> float:
    """Polynomial degree of an expression in the parameters, or in the one named
    (inf: not a polynomial)."""
    if isinstance(node, ast.Expression):
        return _degree(node.body, name)
    if isinstance(node, ast.Constant):
        return 0
    if isinstance(node, ast.Name):
        return 1 if name is None or node.id == name else 0
    if isinstance(node, ast.UnaryOp):
        return _degree(node.operand, name)
    left, right = _degree(node.left, name), _degree(node.right, name)
    if isinstance(node.op, (ast.Add, ast.Sub)):
        return max(left, right)
    if isinstance(node.op, ast.Mult):
        return left + right
    if isinstance(node.op, ast.Div):
        return left if right == 0 else np.inf
    return left * node.right.value                           # Pow: the exponent was checked constant


def _check(node, names: Sequence[str], text: str):
    if isinstance(node, ast.Expression):
        return _check(node.body, names, text)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"{text!r}: {node.value!r} is not a number")
        return
    if isinstance(node, ast.Name):
        if node.id not in names:
            known = ", ".join(names) or "none"
            raise ExpressionError(f"{text!r}: unknown parameter {node.id!r} (parameters: {known})")
        return
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return _check(node.operand, names, text)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        _check(node.left, names, text)
        _check(node.right, names, text)
        if isinstance(node.op, ast.Div) and _degree(node.right) != 0:
            raise ExpressionError(f"{text!r}: divide only by a constant (a coefficient is a polynomial "
                                  f"in the parameters)")
        return
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        _check(node.left, names, text)
        exponent = node.right
        if not (isinstance(exponent, ast.Constant) and isinstance(exponent.value, int)
                and not isinstance(exponent.value, bool) and 0 <= exponent.value <= 8):
            raise ExpressionError(f"{text!r}: ** takes an integer exponent 0..8")
        return
    raise ExpressionError(f"{text!r}: only numbers, parameter names, + - * / ** and parentheses are allowed")


def _evaluate(node, values: Mapping[str, np.ndarray]):
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, values)
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return values[node.id]
    if isinstance(node, ast.UnaryOp):
        inner = _evaluate(node.operand, values)
        return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node.op, ast.Pow):
        return _evaluate(node.left, values) ** node.right.value
    return _BINARY[type(node.op)](_evaluate(node.left, values), _evaluate(node.right, values))


@dataclass(frozen=True)
class Expression:
    """One plant coefficient as a function of the parameters.

    Attributes
    ----------
    text : str
        As written (a number for a fixed coefficient).
    degree : float
        Polynomial degree in the parameters (0 constant, 1 affine).
    """

    text: str
    degree: float
    _tree: object
    _names: tuple

    @property
    def multilinear(self) -> bool:
        """Of degree at most one in each parameter separately (``k*a`` is, ``a**2`` is not)."""
        return all(_degree(self._tree, n) <= 1 for n in self._names)

    @classmethod
    def parse(cls, text, names: Sequence[str]) -> "Expression":
        """Parse ``text`` (a number or an expression string) over ``names``.

        Raises
        ------
        ExpressionError
            Outside the grammar, or an unknown name.
        """
        source = repr(float(text)) if isinstance(text, (int, float)) and not isinstance(text, bool) else str(text)
        if len(source) > MAX_EXPRESSION_CHARS:
            raise ExpressionError(f"{source[:40]!r}...: longer than {MAX_EXPRESSION_CHARS} characters")
        try:
            tree = ast.parse(source.strip(), mode="eval")
            _check(tree, tuple(names), source)
            expression = cls(source, _degree(tree), tree, tuple(names))
            with np.errstate(all="ignore"):
                expression(np.zeros((1, len(names))))       # a constant part that cannot be evaluated
        except SyntaxError:
            raise ExpressionError(f"{source!r}: not an expression") from None
        except (ArithmeticError, RecursionError, MemoryError, ValueError) as error:
            if isinstance(error, ExpressionError):
                raise
            raise ExpressionError(f"{source!r}: cannot be evaluated ({type(error).__name__})") from None
        return expression

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """The coefficient at parameter points ``q`` of shape (..., p)."""
        q = np.asarray(q, dtype=float)
        values = {name: q[..., i] for i, name in enumerate(self._names)}
        out = _evaluate(self._tree, values)
        return np.broadcast_to(np.asarray(out, dtype=float), q.shape[:-1]).copy()


@dataclass(frozen=True)
class UncertainPlant:
    """Plants num(s, q)/den(s, q) for every q in a box.

    Attributes
    ----------
    names : tuple of str
        The parameters.
    low, high : ndarray, shape (p,)
        The box.
    numerator, denominator : tuple of Expression
        Coefficients, highest power first.
    nominal : ndarray, shape (p,)
        The nominal plant's parameters.
    """

    names: tuple
    low: np.ndarray
    high: np.ndarray
    numerator: tuple
    denominator: tuple
    nominal: np.ndarray

    @classmethod
    def from_expressions(cls, parameters: Mapping[str, Sequence[float]], numerator, denominator,
                         nominal: Optional[Mapping[str, float]] = None) -> "UncertainPlant":
        """A parametric family.

        Parameters
        ----------
        parameters : mapping of name -> (low, high)
        numerator, denominator : sequence of number or str
            Coefficients, highest power first.
        nominal : mapping of name -> value, optional
            Default each parameter's low end.
        """
        names = tuple(parameters)
        low = np.array([float(parameters[n][0]) for n in names])
        high = np.array([float(parameters[n][1]) for n in names])
        nom = low.copy() if nominal is None else np.array([float(nominal[n]) for n in names])
        return cls(names, low, high, tuple(Expression.parse(c, names) for c in numerator),
                   tuple(Expression.parse(c, names) for c in denominator), nom)

    @classmethod
    def from_intervals(cls, numerator, denominator, nominal: Optional[Sequence[float]] = None) -> "UncertainPlant":
        """An interval family (Tables 6.1/6.2): each free coefficient is a parameter.

        Parameters
        ----------
        numerator, denominator : sequence of float or (low, high)
            Coefficients, highest power first.
        nominal : sequence of float, optional
            Every coefficient of the nominal plant (numerator then denominator);
            default each interval's low end.
        """
        def interval(c):
            return (float(c[0]), float(c[1])) if isinstance(c, (tuple, list, np.ndarray)) else (float(c), float(c))

        parts = [[interval(c) for c in numerator], [interval(c) for c in denominator]]
        names, bounds, columns = [], {}, []
        for letter, part in zip("ba", parts):
            texts = []
            for power, (lo, hi) in zip(range(len(part) - 1, -1, -1), part):
                if hi > lo:
                    name = f"{letter}{power}"
                    names.append(name)
                    bounds[name] = (lo, hi)
                    texts.append(name)
                else:
                    texts.append(repr(lo))
            columns.append(texts)
        nom = None
        if nominal is not None:
            flat = [interval(c) for c in list(numerator) + list(denominator)]
            free = [i for i, (lo, hi) in enumerate(flat) if hi > lo]
            nom = {name: float(nominal[i]) for name, i in zip(names, free)}
        return cls.from_expressions(bounds, columns[0], columns[1], nom)

    @property
    def size(self) -> int:
        """Number of parameters."""
        return len(self.names)

    @property
    def affine(self) -> bool:
        """Every coefficient affine in the parameters (the edge results apply)."""
        return all(e.degree <= 1 for e in self.numerator + self.denominator)

    @property
    def multilinear(self) -> bool:
        """Every coefficient multilinear: the coefficients over the box lie in the convex
        hull of their values at the vertices (the mapping theorem)."""
        return all(e.multilinear for e in self.numerator + self.denominator)

    def unit_to_box(self, unit) -> np.ndarray:
        """Map points of [0, 1]^p into the box.

        Parameters
        ----------
        unit : array_like, shape (..., p)
            Points of the unit cube.
        """
        return self.low + np.asarray(unit, dtype=float) * (self.high - self.low)

    def coefficients(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator coefficients at parameter points ``q`` (..., p).

        Parameters
        ----------
        q : array_like, shape (..., p)
            Parameter points, in the box's units.

        Returns
        -------
        num : ndarray, shape (..., len(numerator))
        den : ndarray, shape (..., len(denominator))
        """
        q = np.asarray(q, dtype=float)
        num = np.stack([e(q) for e in self.numerator], axis=-1)
        den = np.stack([e(q) for e in self.denominator], axis=-1)
        return num, den

    def polynomials_at(self, q, s) -> tuple[np.ndarray, np.ndarray]:
        """num(s, q) and den(s, q): two (n, m) arrays.

        Parameters
        ----------
        q : array_like, shape (n, p)
            Parameter points.
        s : ndarray of complex, shape (m,)
            Where the polynomials are evaluated.
        """
        num, den = self.coefficients(np.atleast_2d(q))
        powers_n = np.power.outer(s, np.arange(num.shape[1] - 1, -1, -1))    # (m, nn)
        powers_d = np.power.outer(s, np.arange(den.shape[1] - 1, -1, -1))
        return num @ powers_n.T, den @ powers_d.T

    def family(self, q, origin: Optional[Sequence[str]] = None, nominal_index: int = 0) -> PlantFamily:
        """The plants at parameter points ``q`` as a :class:`PlantFamily`.

        Parameters
        ----------
        q : array_like, shape (n, p)
            Parameter points.
        origin : sequence of str, optional
            How each point was made (``vertex``, ``edge``, ...); default ``box``.
        nominal_index : int
            The row that is the nominal plant.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        num, den = self.coefficients(q)
        labels = np.array(list(origin) if origin is not None else ["box"] * q.shape[0])
        return PlantFamily(num, den, nominal_index, labels)

    def vertices(self) -> np.ndarray:
        """Every corner of the box, shape (2^p, p)."""
        return self.unit_to_box(np.array(list(itertools.product([0.0, 1.0], repeat=self.size)))
                                .reshape(-1, self.size))

    def edges(self) -> np.ndarray:
        """Every edge of the box as its two ends, shape (p 2^(p-1), 2, p)."""
        out = []
        for axis in range(self.size):
            others = [j for j in range(self.size) if j != axis]
            for corner in itertools.product([0.0, 1.0], repeat=self.size - 1):
                a = np.zeros(self.size)
                a[others] = corner
                b = a.copy()
                b[axis] = 1.0
                out.append([a, b])
        return self.unit_to_box(np.array(out).reshape(-1, 2, self.size))

    def sample_points(self, edge_points: int = 3, grid_points: int = 3) -> tuple[np.ndarray, list]:
        """Parameter points of :meth:`sample` and how each was made.

        Parameters
        ----------
        edge_points : int
            Evenly spaced points strictly inside each edge.
        grid_points : int
            Points per parameter of the interior grid.

        Returns
        -------
        q : ndarray, shape (n, p)
            The nominal first, then vertices, points inside every edge, a strictly interior grid.
        origin : list of str
        """
        p = self.size
        rows, origin = [], []
        for corner in itertools.product([0.0, 1.0], repeat=p):
            rows.append(corner), origin.append("vertex")
        inner = np.linspace(0, 1, edge_points + 2)[1:-1]
        for axis in range(p):
            others = [j for j in range(p) if j != axis]
            for corner in itertools.product([0.0, 1.0], repeat=p - 1):
                for t in inner:
                    unit = np.zeros(p)
                    unit[others] = corner
                    unit[axis] = t
                    rows.append(unit), origin.append("edge")
        grid = np.linspace(0, 1, grid_points + 2)[1:-1]
        for unit in itertools.product(grid, repeat=p):
            rows.append(unit), origin.append("interior")
        q = self.unit_to_box(np.array(rows, dtype=float).reshape(-1, p))
        match = np.flatnonzero(np.all(np.isclose(q, self.nominal, rtol=1e-12, atol=0), axis=1))
        if match.size:
            q = np.delete(q, match[0], axis=0)
            first = origin.pop(int(match[0]))
        else:
            first = "nominal"
        return np.vstack([self.nominal, q]), [first] + origin

    def sample(self, edge_points: int = 3, grid_points: int = 3) -> PlantFamily:
        """The plants at :meth:`sample_points` (vertices, points along every edge,
        a strictly interior grid; the nominal first).

        Parameters
        ----------
        edge_points : int
            Evenly spaced points strictly inside each edge.
        grid_points : int
            Points per parameter of the interior grid (``grid_points ** p`` plants).

        Returns
        -------
        PlantFamily
        """
        q, origin = self.sample_points(edge_points, grid_points)
        return self.family(q, origin)

    def describe(self, q) -> str:
        """``name=value`` for each parameter (5 significant digits).

        Parameters
        ----------
        q : array_like, shape (p,)
            One parameter point.
        """
        return ", ".join(f"{n}={v:.5g}" for n, v in zip(self.names, np.asarray(q, dtype=float)))

    def check(self) -> None:
        """Raise ValueError where the family cannot be a plant set: the leading
        denominator coefficient reaches zero, a coefficient is not finite, or the
        numerator vanishes, somewhere on the box's vertices or a 5-point grid."""
        if self.size == 0:
            raise ValueError("no coefficient is uncertain: give at least one [low, high] interval "
                             "(a single plant is a list family)")
        unit = np.array(list(itertools.product(np.linspace(0, 1, 5), repeat=self.size))).reshape(-1, self.size) \
            if self.size <= 4 else np.array(list(itertools.product([0.0, 0.5, 1.0], repeat=self.size)))
        q = self.unit_to_box(unit)
        with np.errstate(all="ignore"):
            try:
                num, den = self.coefficients(q)
            except (ArithmeticError, RecursionError, MemoryError):
                raise ValueError("a coefficient cannot be evaluated on the box") from None
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ValueError("a coefficient is not finite on the box")
        lead = den[:, 0]
        if np.any(lead == 0) or np.ptp(np.sign(lead)) > 0:
            raise ValueError("the leading denominator coefficient reaches zero on the box (the plant's "
                             "order would drop)")
        if np.any(np.all(num == 0, axis=1)):
            raise ValueError("the numerator is zero somewhere on the box (a plant that passes nothing)")
