"""CasADi forms of a fuzzy system: the exact inference and lookup tables of its surface.

* :class:`FisFunction`: the :class:`casadi.Function` that :meth:`hedgedyn.fuzzy.Fis.to_casadi`
  returns. It *is* a ``casadi.Function`` (embed it in ``SX``/``MX`` graphs, ``map`` it, generate
  C from it); called with numbers it refuses non-finite inputs like
  :meth:`~hedgedyn.fuzzy.Fis.evaluate`.
* :class:`FisLookup`: a :class:`FisFunction` that interpolates the system's outputs on a
  regular grid over its input ranges (CasADi ``interpolant``: a cubic B-spline, differentiable,
  or piecewise linear), built by :meth:`hedgedyn.fuzzy.Fis.to_lookup`, with the maximum error
  against exact evaluation measured on a finer grid (:attr:`FisLookup.max_error`).

**Non-finite inputs.** :meth:`~hedgedyn.fuzzy.Fis.evaluate` raises on a NaN or infinite input.
A CasADi expression cannot raise: ``SX`` has no exception operation and code generated from a
graph runs without Python. The graphs built here therefore map any non-finite input to NaN
outputs (never to a plausible number: ``fmin``/``fmax``, which the min/max norms and the input
saturation use, return the *other* argument when one is NaN, so without this guard
``f([nan, 1])`` of MATLAB's tipper was 10.004, a plausible tip). Then

* a :class:`FisFunction` called with numbers raises :class:`~hedgedyn.errors.InputError` naming
  the input, before CasADi runs;
* evaluated by CasADi's virtual machine as a call node of a larger ``MX`` graph, it raises
  CasADi's ``nan detected for output`` (the Function is built with ``regularity_check``);
* expanded into a larger ``SX`` graph or generated to C, its outputs are NaN.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from hedgedyn.errors import HedgedynWarning, InputError, InputTypeError

if TYPE_CHECKING:  # type hints only: system.py imports this module
    from hedgedyn.fuzzy.system import Fis

__all__ = [
    "DEFAULT_LOOKUP_POINTS",
    "DEFAULT_REFINE",
    "LOOKUP_METHODS",
    "MAX_LOOKUP_POINTS",
    "FisFunction",
    "FisLookup",
    "LookupAccuracy",
    "LookupTable",
    "build_lookup",
    "collocation_matrix",
    "default_points",
    "finite_guard",
    "not_a_knot",
    "tabulate",
]

#: Grid points per input of :meth:`hedgedyn.fuzzy.Fis.to_lookup` for systems of one or two
#: inputs (more inputs: :func:`default_points`). Chosen from the error/size trade-off measured
#: on the paper's 49-rule fuzzy-PID system (``docs/theory/fuzzy.rst``, "Lookup tables").
DEFAULT_LOOKUP_POINTS = 97
#: Check-grid refinement (default): the error is measured on ``refine * (n - 1) + 1`` points
#: per input, which contain the table's nodes, the cell midpoints and quarter points.
DEFAULT_REFINE = 4
#: Interpolation methods: CasADi's ``"bspline"`` (cubic, not-a-knot, C2) and ``"linear"``.
LOOKUP_METHODS: tuple[str, ...] = ("bspline", "linear")
#: Largest number of points of the table grid and of the check grid (each): a guard against
#: tables that would take minutes to evaluate (exact evaluation of the 49-rule, 3-output
#: fuzzy-PID system costs about 7 µs per point on a loaded 2-core machine).
MAX_LOOKUP_POINTS = 4_000_000


def finite_guard(xs: Sequence[Any], y: Any) -> Any:
    """``y`` where every entry of ``xs`` is finite, NaN otherwise (CasADi ``SX``/``MX``).

    ``x > -inf and x < inf`` is false exactly for NaN and for ``+-inf``; CasADi does not simplify
    it away (it does simplify ``x == x`` to 1). ``if_else`` evaluates both branches, so the
    derivative of the result is that of ``y`` where the inputs are finite.
    """
    ok = None
    for x in xs:
        fin = ca.logic_and(x > -math.inf, x < math.inf)
        ok = fin if ok is None else ca.logic_and(ok, fin)
    return ca.if_else(ok, y, math.nan)


class FisFunction(ca.Function):
    """A :class:`casadi.Function` of a fuzzy system that refuses non-finite numeric inputs.

    It is a ``casadi.Function`` (same node, inputs, outputs: ``x`` (n_inputs, 1) ->
    ``y`` (n_outputs, 1)) whose Python call checks numeric arguments first: a NaN or infinite
    entry raises :class:`~hedgedyn.errors.InputError` naming the FIS input, as
    :meth:`hedgedyn.fuzzy.Fis.evaluate` does. Symbolic (``SX``/``MX``) arguments pass through:
    inside a graph a non-finite input gives NaN outputs (see the module docstring). ``map``
    returns a :class:`FisFunction` too; other derived functions (``jacobian``, ``expand``,
    ...) are plain ``casadi.Function`` objects.

    Parameters
    ----------
    function : casadi.Function
        The compiled inference, one input (n_inputs, 1) or (n_inputs, N).
    fis_name : str
        Name of the system, for messages.
    input_names : sequence of str
        Names of the FIS inputs, in the order of the rows of ``x``.
    """

    def __init__(self, function: ca.Function, fis_name: str, input_names: Sequence[str]) -> None:
        super().__init__(function)
        self._fis_name = str(fis_name)
        self._input_names = tuple(str(n) for n in input_names)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (ca.Function(self), self._fis_name, self._input_names))

    @property
    def fis_name(self) -> str:
        """Name of the fuzzy system."""
        return self._fis_name

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the FIS inputs (rows of ``x``)."""
        return self._input_names

    def map(self, *args: Any, **kwargs: Any) -> FisFunction:
        """:meth:`casadi.Function.map`, still refusing non-finite numbers
        (inputs (n_inputs, N))."""
        return FisFunction(super().map(*args, **kwargs), self._fis_name, self._input_names)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        """Call the Function; numeric arguments must be finite (else InputError)."""
        for value in (*args, *kwargs.values()):
            self._check_finite(value)
        return super().__call__(*args, **kwargs)

    def _check_finite(self, value: Any) -> None:
        if isinstance(value, (ca.SX, ca.MX)):
            return
        try:
            a = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            return  # not numbers (e.g. a list of symbols): CasADi checks it
        bad = ~np.isfinite(a)
        if not bad.any():
            return
        n = len(self._input_names)
        a2 = a.reshape(n, -1) if a.size % n == 0 and (a.ndim < 2 or a.shape[0] == n) else None
        if a2 is None:
            raise InputError(
                f"FIS {self._fis_name!r}: inputs must be finite numbers, got {a.tolist()}"
            )
        row, col = np.argwhere(~np.isfinite(a2))[0]
        where = f" (column {col})" if a2.shape[1] > 1 else ""
        raise InputError(
            f"FIS {self._fis_name!r}: input {self._input_names[row]!r} is {a2[row, col]}{where}; "
            "inputs must be finite numbers"
        )


def _frozen(a: Any) -> NDArray[np.float64]:
    """A read-only float copy of ``a``."""
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True)
class LookupTable:
    """The data of a :class:`FisLookup`.

    Attributes
    ----------
    method : {"bspline", "linear"}
        Interpolation method.
    grid : tuple of numpy.ndarray
        Per input, the abscissae ``linspace(lower, upper, points[i])``.
    values : numpy.ndarray
        Exact outputs (:meth:`hedgedyn.fuzzy.Fis.evaluate`) on the grid, shape
        ``(*points, n_outputs)``: ``values[i, j, :]`` at ``(grid[0][i], grid[1][j])``.
    knots : tuple of numpy.ndarray
        ``"bspline"``: per input, the knot vector of the cubic spline (not-a-knot: the grid's
        ends repeated four times, the second and second-to-last grid points left out);
        ``"linear"``: the grid.
    coefficients : numpy.ndarray
        ``"bspline"``: the spline coefficients, shape ``(*points, n_outputs)`` (the spline
        interpolates ``values`` at the grid points); ``"linear"``: ``values``.
    """

    method: str
    grid: tuple[NDArray[np.float64], ...]
    values: NDArray[np.float64]
    knots: tuple[NDArray[np.float64], ...]
    coefficients: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "grid", tuple(_frozen(g) for g in self.grid))
        object.__setattr__(self, "values", _frozen(self.values))
        object.__setattr__(self, "knots", tuple(_frozen(k) for k in self.knots))
        object.__setattr__(self, "coefficients", _frozen(self.coefficients))

    def __reduce__(self) -> tuple[Any, ...]:  # through __init__: read-only arrays again
        return (type(self), (self.method, self.grid, self.values, self.knots, self.coefficients))

    @property
    def points(self) -> tuple[int, ...]:
        """Grid points per input."""
        return tuple(g.size for g in self.grid)


@dataclass(frozen=True, slots=True)
class LookupAccuracy:
    """The error of a :class:`FisLookup` against exact evaluation, on a check grid.

    Attributes
    ----------
    check_points : tuple of int
        Points per input of the check grid, ``refine * (points[i] - 1) + 1`` (it contains the
        table's nodes, where the error is zero to rounding).
    scale : numpy.ndarray
        Per output, what the errors are divided by: the range ``upper - lower`` (for a Sugeno
        output with ``lower == upper``: the spread of its exact values on the check grid, or 1
        where that is 0 too).
    max_error : numpy.ndarray
        Per output, ``max |table - evaluate| / scale`` on the check grid, shape (n_outputs,).
        A lower bound of the maximum over the whole input box.
    max_error_at : numpy.ndarray
        Per output, the input point of that maximum, shape (n_outputs, n_inputs).
    p99_error : numpy.ndarray
        Per output, the 99th percentile of ``|table - evaluate| / scale`` on the check grid.
    """

    check_points: tuple[int, ...]
    scale: NDArray[np.float64]
    max_error: NDArray[np.float64]
    max_error_at: NDArray[np.float64]
    p99_error: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "check_points", tuple(int(n) for n in self.check_points))
        for name in ("scale", "max_error", "max_error_at", "p99_error"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def __reduce__(self) -> tuple[Any, ...]:  # through __init__: read-only arrays again
        return (
            type(self),
            (self.check_points, self.scale, self.max_error, self.max_error_at, self.p99_error),
        )


class FisLookup(FisFunction):
    """A lookup table of a fuzzy system's outputs: a :class:`FisFunction` ``x -> y``.

    Built by :meth:`hedgedyn.fuzzy.Fis.to_lookup`. Inputs are saturated to their ranges, then
    interpolated on the table (one CasADi B-spline or linear interpolant holding all
    outputs). Use it as the exact function is used: call it, ``map`` it, embed it in ``SX`` or
    ``MX`` graphs, differentiate it (``"bspline"``: twice continuously differentiable;
    ``"linear"``: piecewise linear, its derivative jumps at grid lines), generate C from it.

    The error against exact evaluation is measured when first asked for
    (:attr:`max_error`, :attr:`accuracy`, :meth:`error_report`), on a grid ``refine`` times
    finer than the table: for the fuzzy-PID system's default 97 x 97 table, 148,225 exact
    evaluations (1-3 s on a loaded 2-core machine).

    Parameters
    ----------
    function : casadi.Function
        ``x -> y``, built by :func:`build_lookup`.
    fis : Fis
        The system it tabulates.
    table : LookupTable
        Grid, values and spline data.
    refine : int
        Check-grid refinement (>= 2).
    accuracy : LookupAccuracy or None
        Already measured accuracy (restoring a pickled table), or None to measure on demand.
    """

    def __init__(
        self,
        function: ca.Function,
        fis: Fis,
        table: LookupTable,
        refine: int = DEFAULT_REFINE,
        accuracy: LookupAccuracy | None = None,
    ) -> None:
        super().__init__(function, fis.name, fis.input_names)
        self._fis = fis
        self._table = table
        self._refine = int(refine)
        self._accuracy = accuracy

    def __reduce__(self) -> tuple[Any, ...]:
        return (
            type(self),
            (ca.Function(self), self._fis, self._table, self._refine, self._accuracy),
        )

    @property
    def fis(self) -> Fis:
        """The system the table was built from."""
        return self._fis

    @property
    def table(self) -> LookupTable:
        """Grid, values and spline data."""
        return self._table

    @property
    def method(self) -> str:
        """``"bspline"`` or ``"linear"``."""
        return self._table.method

    @property
    def grid(self) -> tuple[NDArray[np.float64], ...]:
        """Per input, the table's abscissae."""
        return self._table.grid

    @property
    def accuracy(self) -> LookupAccuracy:
        """The measured error (computed on first access, then kept)."""
        if self._accuracy is None:
            self._accuracy = _measure(self, self._fis, self._refine)
        return self._accuracy

    @property
    def max_error(self) -> NDArray[np.float64]:
        """Per output, the largest ``|table - exact|`` on the check grid as a fraction of the
        output's range, shape (n_outputs,) (see :class:`LookupAccuracy`)."""
        return self.accuracy.max_error

    def error_report(self) -> str:
        """Text: per output, the measured maximum and 99th-percentile errors and where the
        maximum is."""
        t, acc = self._table, self.accuracy
        pts = " x ".join(str(p) for p in t.points)
        chk = " x ".join(str(p) for p in acc.check_points)
        lines = [f"FIS {self._fis_name!r}: {t.method} table of {pts} points, checked on {chk}"]
        for o, name in enumerate(self._fis.output_names):
            at = ", ".join(
                f"{n}={v:.6g}" for n, v in zip(self._input_names, acc.max_error_at[o], strict=True)
            )
            lines.append(
                f"  {name}: max error {acc.max_error[o]:.2e} of its range at ({at}), "
                f"99th percentile {acc.p99_error[o]:.2e}"
            )
        return "\n".join(lines)


def default_points(n_inputs: int) -> int:
    """Default grid points per input: 97 for one or two inputs, else ``floor(97 **
    (2 / n_inputs))`` (a table of at most 97 x 97 = 9409 points), at least 4.

    97 is the smallest of the grids aligned with the fuzzy-PID system's MF centres and
    crossing points (``12 k + 1`` points) whose B-spline error is below the error of MATLAB's
    101-point output sampling on every output (``docs/theory/fuzzy.rst``, "Lookup tables").
    """
    if n_inputs <= 2:
        return DEFAULT_LOOKUP_POINTS
    return max(4, math.floor(DEFAULT_LOOKUP_POINTS ** (2.0 / n_inputs) + 1e-9))


def _points(fis: Fis, points: int | Sequence[int] | None, method: str) -> tuple[int, ...]:
    if points is None:
        pts = (default_points(fis.n_inputs),) * fis.n_inputs
    elif isinstance(points, (int, np.integer)) and not isinstance(points, bool):
        pts = (int(points),) * fis.n_inputs
    elif isinstance(points, Sequence) and not isinstance(points, str):
        if len(points) != fis.n_inputs or not all(
            isinstance(p, (int, np.integer)) and not isinstance(p, bool) for p in points
        ):
            raise InputError(
                f"FIS {fis.name!r}: points must be an integer or {fis.n_inputs} integers (one "
                f"per input {fis.input_names}), got {points!r}"
            )
        pts = tuple(int(p) for p in points)
    else:
        raise InputTypeError(
            f"FIS {fis.name!r}: points must be an integer or a sequence of integers, got "
            f"{type(points).__name__}"
        )
    least = 4 if method == "bspline" else 2
    if min(pts) < least:
        raise InputError(
            f"FIS {fis.name!r}: a {method} table needs at least {least} points per input, got "
            f"points = {list(pts)}"
        )
    return pts


def _check_size(fis: Fis, label: str, counts: Sequence[int]) -> None:
    total = math.prod(counts)
    if total > MAX_LOOKUP_POINTS:
        raise InputError(
            f"FIS {fis.name!r}: the {label} would have {total} points "
            f"({' x '.join(map(str, counts))}), more than MAX_LOOKUP_POINTS = "
            f"{MAX_LOOKUP_POINTS}; use fewer points per input or a smaller refine"
        )


def _mesh(grid: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
    """All grid points as rows (N, n_inputs), the first input varying fastest (CasADi's
    column-major order of interpolant values and B-spline coefficients)."""
    mesh = np.meshgrid(*grid, indexing="ij")
    return np.stack([m.ravel(order="F") for m in mesh], axis=1)


def _to_tensor(rows: NDArray[np.float64], points: Sequence[int]) -> NDArray[np.float64]:
    """(N, m) values in :func:`_mesh` order -> tensor (*points, m)."""
    d = len(points)
    t = rows.reshape(*reversed(points), rows.shape[1])
    return t.transpose(*reversed(range(d)), d)


def _to_flat(tensor: NDArray[np.float64]) -> NDArray[np.float64]:
    """Tensor (*points, m) -> CasADi's flat layout (output fastest, then the first input)."""
    d = tensor.ndim - 1
    return tensor.transpose(*reversed(range(d)), d).ravel()


def not_a_knot(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Knot vector of the cubic not-a-knot spline through the points ``x`` (n >= 4).

    The ends repeated four times and the interior points but the second and the second-to-last
    (de Boor, *A Practical Guide to Splines*, 1978, ch. IX; CasADi's ``bspline`` interpolant
    and MATLAB's ``spline`` use the same end condition).
    """
    return np.concatenate([[x[0]] * 4, x[2:-2], [x[-1]] * 4])


def collocation_matrix(x: NDArray[np.float64], knots: NDArray[np.float64]) -> NDArray[np.float64]:
    """The cubic B-spline basis on ``knots`` at the points ``x``: ``A[i, j] = B_j(x_i)``.

    Evaluated by CasADi's ``bspline`` (the code that evaluates the tables) with the identity as
    coefficients, so the fit interpolates exactly what the table computes. SciPy's
    ``BSpline.design_matrix(x, knots, 3)`` is the same matrix to 2e-16
    (``tests/test_fuzzy_lookup.py``); CasADi is used because importing ``scipy.interpolate``
    costs 0.6 s, a third of ``hedgedyn table1``.
    """
    n = len(knots) - 4
    u = ca.MX.sym("u")
    basis = ca.bspline(u, ca.DM(np.eye(n).ravel()), [list(map(float, knots))], [3], n, {})
    fn = ca.Function("bspline_basis", [u], [basis])
    return np.asarray(fn.map(len(x))(np.asarray(x, dtype=float)[None, :])).T


def _fit_bspline(
    grid: Sequence[NDArray[np.float64]], values: NDArray[np.float64]
) -> tuple[tuple[NDArray[np.float64], ...], NDArray[np.float64]]:
    """Knots and coefficients of the tensor-product cubic spline interpolating ``values``.

    The interpolation conditions ``sum_j B_j(x_i) c_j = v_i`` of a tensor-product spline
    factor per axis, so the coefficients are ``values`` with each axis multiplied by the
    inverse of that axis's (n_i x n_i) collocation matrix: one small solve per input instead
    of CasADi's one sparse solve of size ``prod(n_i)`` (0.1 s against 36 s for 10^4 points on
    4 inputs; same coefficients to 1e-14).
    """
    knots = tuple(not_a_knot(g) for g in grid)
    coef = values
    for axis, (g, k) in enumerate(zip(grid, knots, strict=True)):
        A = collocation_matrix(g, k)
        moved = np.moveaxis(coef, axis, 0)
        solved = np.linalg.solve(A, moved.reshape(moved.shape[0], -1)).reshape(moved.shape)
        coef = np.moveaxis(solved, 0, axis)
    return knots, np.ascontiguousarray(coef)


def tabulate(
    evaluate: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    lower: Sequence[float],
    upper: Sequence[float],
    points: Sequence[int],
    *,
    method: Literal["bspline", "linear"] = "bspline",
    name: str = "table",
) -> tuple[FisFunction, LookupTable]:
    """A lookup table of any vectorised function on a box, as a ``casadi.Function``.

    What :meth:`hedgedyn.fuzzy.Fis.to_lookup` builds for a fuzzy system, for a function given
    by its values: ``evaluate(rows)`` with ``rows`` of shape ``(N, d)`` (one point per row)
    returns ``(N, m)``. It is evaluated once at the points of the regular grid
    ``linspace(lower[i], upper[i], points[i])`` and interpolated (``"bspline"``: the cubic
    not-a-knot spline through the values, twice continuously differentiable; ``"linear"``:
    multilinear). The Function (``x`` (d, 1) -> ``y`` (m, 1), named ``name``; a
    :class:`FisFunction` whose inputs are named ``x1 .. xd``) saturates its inputs to the box;
    called with numbers it refuses a non-finite input (:class:`~hedgedyn.errors.InputError`),
    inside a graph it gives NaN for one (:func:`finite_guard`); it holds
    one CasADi B-spline node for all ``m`` outputs, so ``m`` outputs on one grid cost one
    spline evaluation instead of ``m``.

    Returns
    -------
    (FisFunction, LookupTable)
        The interpolating Function and its data (grid, values, knots, coefficients).

    Raises
    ------
    hedgedyn.errors.InputError
        For an unknown method, bounds that are not finite with ``lower < upper``, too few
        points, or values of the wrong shape or not finite.
    """
    if method not in LOOKUP_METHODS:
        raise InputError(f"lookup method must be one of {LOOKUP_METHODS}, got {method!r}")
    lo = np.asarray(lower, dtype=np.float64).ravel()
    hi = np.asarray(upper, dtype=np.float64).ravel()
    if not all(isinstance(p, (int, np.integer)) and not isinstance(p, bool) for p in points):
        raise InputError(f"points must be integers, one per input, got {list(points)!r}")
    pts = [int(p) for p in points]
    d = lo.size
    if hi.size != d or len(pts) != d or d == 0:
        raise InputError(
            f"lower, upper and points need one entry per input, got {lo.size}, {hi.size} and "
            f"{len(pts)}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise InputError(
            f"the box must be finite with lower < upper, got {lo.tolist()} and {hi.tolist()}"
        )
    least = 4 if method == "bspline" else 2
    if min(pts) < least:
        raise InputError(f"{method!r} needs at least {least} points per input, got {pts}")
    if math.prod(pts) > MAX_LOOKUP_POINTS:
        raise InputError(
            f"the table {name!r} would have {math.prod(pts)} points, more than "
            f"MAX_LOOKUP_POINTS = {MAX_LOOKUP_POINTS}"
        )
    grid = tuple(np.linspace(a, b, n) for a, b, n in zip(lo, hi, pts, strict=True))
    rows = _mesh(grid)
    exact = np.asarray(evaluate(rows), dtype=np.float64)
    exact = exact.reshape(rows.shape[0], -1) if exact.ndim < 2 else exact
    if exact.shape[0] != rows.shape[0] or exact.ndim != 2 or exact.shape[1] == 0:
        raise InputError(
            f"evaluate must return shape ({rows.shape[0]}, n_outputs) for {rows.shape[0]} "
            f"points, got {np.shape(exact)}"
        )
    if not np.all(np.isfinite(exact)):
        raise InputError(f"evaluate returned non-finite values on the grid of {name!r}")
    m = exact.shape[1]
    values = _to_tensor(exact, pts)
    # The table: an MX Function (CasADi's B-spline node has no SX form), kept as one call
    # node (never_inline) so that the lookup also sits inside SX graphs.
    u = ca.MX.sym("u", d)
    if method == "bspline":
        knots, coef = _fit_bspline(grid, values)
        spline = ca.bspline(u, ca.DM(_to_flat(coef)), [k.tolist() for k in knots], [3] * d, m, {})
    else:
        knots, coef = grid, values
        interp = ca.interpolant(
            f"{name}_linear", "linear", [g.tolist() for g in grid], _to_flat(values).tolist()
        )
        spline = interp(u)
    inner = ca.Function(f"{name}_table", [u], [spline], ["x"], ["y"], {"never_inline": True})
    # Saturate to the box (the B-spline is 0 outside its knots), then the NaN guard.
    x = ca.SX.sym("x", d)
    xs = [ca.fmin(ca.fmax(x[i], lo[i]), hi[i]) for i in range(d)]
    y = finite_guard([x[i] for i in range(d)], inner(ca.vertcat(*xs)))
    f = ca.Function(name, [x], [y], ["x"], ["y"], {"regularity_check": True})
    table = LookupTable(method=method, grid=grid, values=values, knots=knots, coefficients=coef)
    # called with numbers, a non-finite input raises InputError naming it (not CasADi's error)
    return FisFunction(f, name, [f"x{i + 1}" for i in range(d)]), table


def build_lookup(
    fis: Fis,
    points: int | Sequence[int] | None = None,
    *,
    method: Literal["bspline", "linear"] = "bspline",
    refine: int = DEFAULT_REFINE,
) -> FisLookup:
    """A lookup table of ``fis``; see :meth:`hedgedyn.fuzzy.Fis.to_lookup`."""
    if method not in LOOKUP_METHODS:
        raise InputError(f"lookup method must be one of {LOOKUP_METHODS}, got {method!r}")
    pts = _points(fis, points, method)
    if not isinstance(refine, (int, np.integer)) or isinstance(refine, bool) or refine < 2:
        raise InputError(f"refine must be an integer >= 2, got {refine!r}")
    _check_size(fis, "table", pts)
    _check_size(fis, "check grid", [int(refine) * (p - 1) + 1 for p in pts])
    lo = [v.range[0] for v in fis.inputs]
    hi = [v.range[1] for v in fis.inputs]

    def exact(rows: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.atleast_2d(fis.evaluate(rows)).reshape(rows.shape[0], fis.n_outputs)

    f, table = tabulate(exact, lo, hi, pts, method=method, name="fis_lookup")
    return FisLookup(f, fis, table, int(refine))


def _measure(lookup: FisLookup, fis: Fis, refine: int) -> LookupAccuracy:
    """Error of ``lookup`` against ``fis.evaluate`` on the grid ``refine`` times finer."""
    check = tuple(refine * (g.size - 1) + 1 for g in lookup.grid)
    fine = tuple(
        np.linspace(v.range[0], v.range[1], n) for v, n in zip(fis.inputs, check, strict=True)
    )
    rows = _mesh(fine)
    with warnings.catch_warnings():
        # the table holds evaluate's no-rule-fired midpoints too; building it warned already
        warnings.simplefilter("ignore", HedgedynWarning)
        exact = np.atleast_2d(fis.evaluate(rows)).reshape(rows.shape[0], fis.n_outputs)
    plain = ca.Function(lookup)  # the rows are finite: skip the Python check
    table = np.empty_like(exact)
    for k in range(0, rows.shape[0], 65536):  # bounded work arrays
        block = rows[k : k + 65536]
        table[k : k + block.shape[0]] = np.asarray(plain.map(block.shape[0])(block.T)).T
    scale = np.array([v.range[1] - v.range[0] for v in fis.outputs], dtype=np.float64)
    spread = np.ptp(exact, axis=0)
    scale = np.where(scale > 0.0, scale, np.where(spread > 0.0, spread, 1.0))
    err = np.abs(table - exact) / scale
    worst = np.argmax(err, axis=0)
    return LookupAccuracy(
        check_points=check,
        scale=scale,
        max_error=err[worst, np.arange(fis.n_outputs)],
        max_error_at=rows[worst],
        p99_error=np.percentile(err, 99.0, axis=0),
    )
