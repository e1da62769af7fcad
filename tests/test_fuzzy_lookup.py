"""Tests of hedgedyn/fuzzy/lookup.py: lookup tables of fuzzy systems (issue 11, item 2) and the
non-finite-refusing CasADi Function (issue 16, item 11).

Oracles: exact evaluation (:meth:`Fis.evaluate`, itself checked against MATLAB and fuzzylite
in test_fuzzy_system.py / test_fuzzy_fisio.py) on points the table was not built on; analytic
functions (a Sugeno system whose output is linear in its inputs); SciPy's interpolating
splines (FITPACK ``RectBivariateSpline`` with ``s=0``, ``RegularGridInterpolator``) and
CasADi's own B-spline fit on the same data; central finite differences for the Jacobian.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import warnings

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import BSpline, RectBivariateSpline, RegularGridInterpolator

from hedgedyn._jit import c_compiler, compile_function
from hedgedyn.control.fuzzy_pid import fuzzy_pid_fis
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.fuzzy import Fis, MembershipFunction, NoRuleFiredWarning, Rule, Variable
from hedgedyn.fuzzy.lookup import (
    MAX_LOOKUP_POINTS,
    FisFunction,
    FisLookup,
    collocation_matrix,
    default_points,
    not_a_knot,
    tabulate,
)

MF = MembershipFunction
RANGES = np.array([6.0, 0.06, 1.2])  # fuzzy-PID output ranges dKp, dKi, dKd (section 4.4.1)


@pytest.fixture(scope="module")
def pid() -> Fis:
    return fuzzy_pid_fis()


def _eval(f: ca.Function, X: np.ndarray) -> np.ndarray:
    """Rows X (N, n_in) through a casadi.Function -> (N, n_out)."""
    return np.asarray(f.map(X.shape[0])(X.T)).T


def _box_points(fis: Fis, n: int, seed: int) -> np.ndarray:
    lo = np.array([v.range[0] for v in fis.inputs])
    hi = np.array([v.range[1] for v in fis.inputs])
    return np.random.default_rng(seed).uniform(lo, hi, (n, fis.n_inputs))


def linear_sugeno() -> Fis:
    """Two inputs, every rule with the same linear consequent per output, so the weighted
    average is exactly z1 = 0.7 x1 - 1.3 x2 + 2.5 and z2 = -0.2 x1 + 0.05 x2 (the second output
    with an empty range: MATLAB's juggler.fis has such outputs)."""
    x1 = Variable(
        "x1", (-2.0, 3.0), (MF("a", "gaussmf", (1.0, -2.0)), MF("b", "gaussmf", (1.2, 3.0)))
    )
    x2 = Variable(
        "x2",
        (10.0, 14.0),
        (
            MF("c", "trimf", (8.0, 10.0, 12.5)),
            MF("d", "gaussmf", (1.0, 12.0)),
            MF("e", "trapmf", (11.0, 13.0, 14.0, 16.0)),
        ),
    )
    z1 = Variable("z1", (-20.0, 10.0), (MF("lin", "linear", (0.7, -1.3, 2.5)),))
    z2 = Variable("z2", (0.0, 0.0), (MF("lin", "linear", (-0.2, 0.05, 0.0)),))
    rules = tuple(Rule((i, j), (1, 1)) for i in (1, 2) for j in (1, 2, 3))
    return Fis("linear", "sugeno", (x1, x2), (z1, z2), rules)


def _linear_truth(X: np.ndarray) -> np.ndarray:
    return np.column_stack([0.7 * X[:, 0] - 1.3 * X[:, 1] + 2.5, -0.2 * X[:, 0] + 0.05 * X[:, 1]])


# ------------------------------------------------------------------------------------------
# accuracy
# ------------------------------------------------------------------------------------------
def test_default_table_against_exact_evaluation_on_finer_points(pid: Fis) -> None:
    lut = pid.to_lookup()
    assert isinstance(lut, FisLookup) and isinstance(lut, ca.Function)
    assert lut.table.points == (97, 97) and lut.method == "bspline"
    # 4000 random points (not on the table's or the check grid's lines) and the corners
    X = np.vstack([_box_points(pid, 4000, seed=1), [[-6, -3], [-6, 3], [6, -3], [6, 3]]])
    err = np.abs(_eval(lut, X) - pid.evaluate(X)) / RANGES
    # measured on the 385 x 385 check grid (docs/theory/fuzzy.rst, "Lookup tables"):
    # 2.14e-3, 2.13e-3, 5.82e-3 of the ranges; random points may fall between check points
    bound = np.array([2.5e-3, 2.5e-3, 6.5e-3])
    assert np.all(err.max(axis=0) <= bound), err.max(axis=0)
    acc = lut.accuracy
    assert acc.check_points == (385, 385)
    assert np.all(acc.max_error <= bound) and np.all(acc.max_error >= 0.8 * err.max(axis=0))
    np.testing.assert_allclose(acc.scale, RANGES, rtol=1e-15)
    np.testing.assert_array_equal(lut.max_error, acc.max_error)


def test_default_error_is_below_matlabs_output_sampling_error(pid: Fis) -> None:
    """The default's rationale: the table moves the surface less than MATLAB's 101-point
    sampling of the output ranges does (against 5001 points, a near-continuous centroid)."""
    X = _box_points(pid, 2000, seed=2)
    sampling = np.abs(pid.evaluate(X) - fuzzy_pid_fis(num_points=5001).evaluate(X)) / RANGES
    table = np.abs(_eval(pid.to_lookup(), X) - pid.evaluate(X)) / RANGES
    assert np.all(table.max(axis=0) < sampling.max(axis=0)), (table.max(0), sampling.max(0))


def test_measured_error_is_the_check_grid_maximum(pid: Fis) -> None:
    lut = pid.to_lookup(25, refine=3)
    e = np.linspace(-6, 6, 73)  # 3 * (25 - 1) + 1 check points per input
    ec = np.linspace(-3, 3, 73)
    X = np.array([[a, b] for b in ec for a in e])
    err = np.abs(_eval(lut, X) - pid.evaluate(X)) / RANGES
    acc = lut.accuracy
    np.testing.assert_allclose(acc.max_error, err.max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(acc.p99_error, np.percentile(err, 99, axis=0), rtol=1e-12)
    for o in range(3):
        assert err[np.all(acc.max_error_at[o] == X, axis=1), o][0] == pytest.approx(
            acc.max_error[o], rel=1e-12
        )
    report = lut.error_report()
    assert "bspline table of 25 x 25 points, checked on 73 x 73" in report
    assert f"dKd: max error {acc.max_error[2]:.2e} of its range" in report


@pytest.mark.parametrize("method", ["bspline", "linear"])
def test_linear_sugeno_is_reproduced(method: str) -> None:
    """An output linear in the inputs is reproduced by either interpolant (exactly, up to
    rounding: a cubic spline reproduces polynomials of degree <= 3)."""
    fis = linear_sugeno()
    truth_on_grid = _linear_truth(_box_points(fis, 200, seed=3))
    assert np.allclose(fis.evaluate(_box_points(fis, 200, seed=3)), truth_on_grid, atol=1e-13)
    lut = fis.to_lookup((5, 7), method=method)
    X = _box_points(fis, 500, seed=4)
    np.testing.assert_allclose(_eval(lut, X), _linear_truth(X), rtol=0, atol=1e-12)
    acc = lut.accuracy
    assert np.all(acc.max_error < 1e-12)
    # z2's range is empty: errors are relative to the spread of its values instead
    spread = np.ptp(_linear_truth(np.array([[-2, 10], [3, 10], [-2, 14], [3, 14]]))[:, 1])
    assert acc.scale[0] == 30.0 and acc.scale[1] == pytest.approx(spread, rel=1e-12)


def test_bspline_is_the_interpolating_cubic_spline(pid: Fis) -> None:
    """Same spline as FITPACK's interpolating spline (s = 0) through the same grid values."""
    lut = pid.to_lookup(25)
    g, V = lut.grid, lut.table.values
    np.testing.assert_allclose(
        V.reshape(-1, 3),
        pid.evaluate(np.array([[a, b] for a in g[0] for b in g[1]])),
        rtol=0,
        atol=1e-15,
    )
    X = _box_points(pid, 600, seed=5)
    ours = _eval(lut, X)
    for o in range(3):
        ref = RectBivariateSpline(g[0], g[1], V[..., o], kx=3, ky=3, s=0).ev(X[:, 0], X[:, 1])
        assert np.abs(ours[:, o] - ref).max() <= 1e-12 * RANGES[o]
    np.testing.assert_array_equal(lut.table.knots[0], not_a_knot(g[0]))
    lin = pid.to_lookup(25, method="linear")
    ref = RegularGridInterpolator(lin.grid, lin.table.values, method="linear")(X)
    np.testing.assert_allclose(_eval(lin, X), ref, rtol=0, atol=1e-13)


def sugeno3() -> Fis:
    """Three inputs, different linear consequents: a rational, non-polynomial surface."""
    ins = tuple(
        Variable(n, r, (MF("lo", "gaussmf", (s, r[0])), MF("hi", "gaussmf", (s, r[1]))))
        for n, r, s in (("a", (0.0, 1.0), 0.4), ("b", (-1.0, 2.0), 1.1), ("c", (5.0, 6.0), 0.5))
    )
    out = Variable(
        "y",
        (-5.0, 5.0),
        (MF("p", "linear", (1.0, -0.5, 0.2, 0.0)), MF("q", "linear", (-2.0, 0.3, 0.1, 1.0))),
    )
    rules = tuple(
        Rule((i, j, k), (1 + (i + j + k) % 2,)) for i in (1, 2) for j in (1, 2) for k in (1, 2)
    )
    return Fis("three", "sugeno", ins, (out,), rules)


@pytest.mark.parametrize("n", [4, 5, 7, 97])
def test_collocation_matrix_is_scipys_design_matrix(n: int) -> None:
    """The basis the fit inverts (CasADi's B-spline) against SciPy's, ends included."""
    x = np.linspace(-3.0, 2.0, n)
    knots = not_a_knot(x)
    A = collocation_matrix(x, knots)
    ref = BSpline.design_matrix(x, knots, 3).toarray()
    assert A.shape == (n, n)
    np.testing.assert_allclose(A, ref, rtol=0, atol=1e-15)
    # between the nodes too (not only where the fit evaluates it)
    mid = 0.5 * (x[1:] + x[:-1])
    np.testing.assert_allclose(
        collocation_matrix(mid, knots), BSpline.design_matrix(mid, knots, 3).toarray(), atol=1e-15
    )


def test_three_inputs_match_casadis_own_bspline_fit() -> None:
    """The separable fit gives the spline that CasADi's one-big-solve interpolant gives."""
    fis = sugeno3()
    lut = fis.to_lookup((6, 5, 4))
    g = lut.grid
    V = lut.table.values[..., 0]
    np.testing.assert_allclose(
        V[2, 3, 1], fis.evaluate([g[0][2], g[1][3], g[2][1]])[0], rtol=0, atol=1e-15
    )
    ref = ca.interpolant("ref", "bspline", [x.tolist() for x in g], V.ravel(order="F").tolist())
    X = _box_points(fis, 300, seed=6)
    np.testing.assert_allclose(_eval(lut, X), _eval(ref, X), rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["bspline", "linear"])
def test_nodes_reproduce_evaluate(pid: Fis, method: str) -> None:
    lut = pid.to_lookup((13, 19), method=method)
    nodes = np.array([[a, b] for a in lut.grid[0] for b in lut.grid[1]])
    np.testing.assert_allclose(_eval(lut, nodes), pid.evaluate(nodes), rtol=0, atol=1e-14)


# ------------------------------------------------------------------------------------------
# derivatives, graphs, saturation
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["bspline", "linear"])
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_jacobian_matches_finite_differences(pid: Fis, method: str, sym) -> None:
    lut = pid.to_lookup(49, method=method)
    x = sym.sym("x", 2)
    jac = ca.Function("jacobian", [x], [ca.jacobian(lut(x), x)])
    plain = ca.Function(lut)
    h = 1e-6  # cells are 0.25 x 0.125 wide: random points are almost surely > h off a line
    for x0 in _box_points(pid, 12, seed=7) * 0.98:
        J = np.array(jac(x0))
        fd = np.column_stack(
            [
                (np.array(plain(x0 + h * e)) - np.array(plain(x0 - h * e))).ravel() / (2 * h)
                for e in np.eye(2)
            ]
        )
        # central differences: error ~ h^2 f''' (spline) or 0 (linear, inside a cell)
        np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-7 * RANGES.max())
    if method == "bspline":  # twice differentiable: a Hessian exists and is symmetric
        H = np.array(ca.Function("H", [x], [ca.hessian(lut(x)[0], x)[0]])([1.0, 0.5]))
        np.testing.assert_allclose(H, H.T, rtol=1e-12)


def test_inputs_outside_the_ranges_saturate(pid: Fis) -> None:
    lut = pid.to_lookup(25)
    corner = np.array(lut([100.0, -100.0])).ravel()
    # (6, -3) is a grid node, where the table equals evaluate; as evaluate with clip_inputs
    np.testing.assert_allclose(corner, pid.evaluate([6.0, -3.0]), rtol=0, atol=1e-15)
    clipped = dataclasses.replace(pid, clip_inputs=True)
    np.testing.assert_allclose(corner, clipped.evaluate([100.0, -100.0]), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.array(lut([7.5, 0.3])), np.array(lut([6.0, 0.3])))
    # evaluate without clip_inputs (MATLAB's default) keeps going beyond the range
    assert not np.allclose(pid.evaluate([7.5, 0.3]), pid.evaluate([6.0, 0.3]))
    x = ca.SX.sym("x", 2)
    J = np.array(ca.Function("J", [x], [ca.jacobian(lut(x), x)])([7.5, 0.3]))
    assert np.all(J[:, 0] == 0.0) and np.any(J[:, 1] != 0.0)


def test_works_inside_sx_and_mx_graphs_and_compiled(pid: Fis) -> None:
    lut = pid.to_lookup(13)
    X = _box_points(pid, 5, seed=8)
    expected = pid.evaluate(X)  # 13 points: coarse, so compare with the table itself below
    table = _eval(lut, X)
    assert np.abs(table - expected).max(axis=0).max() < 0.06 * RANGES.max()
    for sym in (ca.SX, ca.MX):
        e = sym.sym("e", 2)
        two = ca.Function("two", [e], [ca.vertcat(lut(e), 2 * lut(e[::-1] * 0.5))])
        out = np.array(two.map(5)(X.T)).T
        np.testing.assert_allclose(out[:, :3], table, rtol=1e-14)
        np.testing.assert_allclose(out[:, 3:], 2 * _eval(lut, X[:, ::-1] * 0.5), rtol=1e-14)
    if c_compiler() is None:
        pytest.skip("no C compiler")
    compiled = compile_function(ca.Function(lut))
    np.testing.assert_allclose(_eval(compiled, X), table, rtol=1e-14)


def test_nonfinite_inputs_refused(pid: Fis) -> None:
    lut = pid.to_lookup(13)
    with pytest.raises(InputError, match=r"FIS 'fuzzy_pid': input 'EC' is nan"):
        lut([0.0, math.nan])
    with pytest.raises(InputError, match=r"input 'E' is inf \(column 1\)"):
        lut.map(2)(np.array([[0.0, math.inf], [0.0, 0.0]]))
    assert isinstance(lut.map(2), FisFunction)
    x = ca.SX.sym("x", 2)
    g = ca.Function("g", [x], [lut(x)])  # in a graph: NaN out, never a number
    assert np.isnan(np.array(g([math.nan, 0.0]))).all()
    assert np.isnan(np.array(g([0.0, -math.inf]))).all()


# ------------------------------------------------------------------------------------------
# options, errors, lifetime
# ------------------------------------------------------------------------------------------
def test_default_points() -> None:
    assert default_points(1) == default_points(2) == 97
    assert default_points(3) == 21  # floor(97 ** (2/3)) = floor(21.1): 9261 <= 9409 points
    assert default_points(4) == 9 and default_points(12) == 4


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"points": 3}, InputError, r"at least 4 points per input, got points = \[3, 3\]"),
        ({"points": 1, "method": "linear"}, InputError, r"at least 2 points"),
        ({"points": (10, 10, 10)}, InputError, r"2 integers \(one per input \('E', 'EC'\)\)"),
        ({"points": (10, 10.5)}, InputError, r"points must be an integer or 2 integers"),
        ({"points": "10"}, InputTypeError, r"got str"),
        ({"method": "cubic"}, InputError, r"one of \('bspline', 'linear'\), got 'cubic'"),
        ({"refine": 1}, InputError, r"refine must be an integer >= 2, got 1"),
        ({"points": 3000}, InputError, r"9000000 points \(3000 x 3000\), more than"),
        ({"points": 1001, "refine": 3}, InputError, r"check grid would have 9006001 points"),
    ],
)
def test_bad_options(pid: Fis, kwargs: dict, error: type, match: str) -> None:
    assert MAX_LOOKUP_POINTS == 4_000_000
    with pytest.raises(error, match=match):
        pid.to_lookup(**kwargs)


def test_cached_and_picklable(pid: Fis) -> None:
    lut = pid.to_lookup(13)
    assert pid.to_lookup(13) is lut
    lut.accuracy  # measured before pickling: kept
    back = pickle.loads(pickle.dumps(lut))
    assert isinstance(back, FisLookup) and back.fis == pid
    X = _box_points(pid, 20, seed=9)
    np.testing.assert_array_equal(_eval(back, X), _eval(lut, X))
    np.testing.assert_array_equal(back.max_error, lut.max_error)
    assert not back.table.values.flags.writeable


def test_no_rule_fired_regions_hold_evaluates_midpoint() -> None:
    gap = Fis(
        "gap",
        "mamdani",
        (Variable("x", (0.0, 10.0), (MF("low", "trimf", (0.0, 1.0, 2.0)),)),),
        (Variable("y", (0.0, 10.0), (MF("B", "trimf", (0.0, 1.0, 2.0)),)),),
        (Rule((1,), (1,)),),
    )
    with pytest.warns(NoRuleFiredWarning):
        lut = gap.to_lookup(11, method="linear")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoRuleFiredWarning)
        assert float(lut(6.0)) == gap.evaluate([6.0])[0] == 5.0  # MATLAB: the midpoint


def _smooth(rows: np.ndarray) -> np.ndarray:
    x, y = rows[:, 0], rows[:, 1]
    return np.column_stack([np.sin(x) * np.cos(2 * y), np.exp(0.3 * x) - y**2, x * y])


def test_tabulate_interpolates_a_smooth_function_to_the_cubic_rate() -> None:
    # A cubic spline's error on a smooth function falls as h^4: 41 -> 81 points per input
    # divides it by about 16. The analytic function is the oracle, off the nodes.
    X = np.random.default_rng(7).uniform([-2.0, -1.0], [2.0, 1.0], (2000, 2))
    errors = []
    for n in (41, 81):
        f, table = tabulate(_smooth, [-2.0, -1.0], [2.0, 1.0], (n, n), name="smooth")
        assert table.points == (n, n) and f.name() == "smooth"
        errors.append(np.abs(_eval(f, X) - _smooth(X)).max(axis=0))
    assert np.all(errors[0] < 1e-5)
    assert np.all(errors[1][:2] < errors[0][:2] / 10)  # x*y is exact for both
    np.testing.assert_allclose(errors[1][2], 0.0, atol=1e-12)


def test_tabulate_outputs_share_one_spline_and_equal_separate_tables() -> None:
    both, _ = tabulate(_smooth, [-2.0, -1.0], [2.0, 1.0], (9, 7))
    X = np.random.default_rng(8).uniform([-2.0, -1.0], [2.0, 1.0], (300, 2))
    for k in range(3):
        one, _ = tabulate(lambda r, k=k: _smooth(r)[:, k], [-2.0, -1.0], [2.0, 1.0], (9, 7))
        np.testing.assert_allclose(_eval(both, X)[:, k], _eval(one, X)[:, 0], atol=1e-13)
    # inputs saturate to the box; a non-finite input is refused (numbers) or gives NaN (in a
    # compiled graph), never a plausible number
    out = np.asarray(both(ca.DM([5.0, -9.0]))).ravel()
    np.testing.assert_allclose(out, _smooth(np.array([[2.0, -1.0]]))[0], atol=1e-12)
    with pytest.raises(InputError, match="input 'x1' is nan"):
        both(np.array([np.nan, 0.0]))
    x = ca.SX.sym("x", 2)
    g = compile_function(ca.Function("g", [x], [both(x)])) if c_compiler() else None
    if g is not None:
        assert np.all(np.isnan(np.asarray(g([np.nan, 0.0]))))


@pytest.mark.parametrize(
    ("evaluate", "lower", "upper", "points", "match"),
    [
        (_smooth, [0.0, 0.0], [1.0, 0.0], (5, 5), "lower < upper"),
        (_smooth, [0.0, np.nan], [1.0, 1.0], (5, 5), "lower < upper"),
        (_smooth, [0.0], [1.0, 1.0], (5, 5), "one entry per input"),
        (_smooth, [0.0, 0.0], [1.0, 1.0], (3, 5), "at least 4 points"),
        (lambda r: _smooth(r)[:-1], [0.0, 0.0], [1.0, 1.0], (5, 5), "evaluate must return"),
        (lambda r: _smooth(r) / 0.0, [0.0, 0.0], [1.0, 1.0], (5, 5), "non-finite values"),
        (_smooth, [0.0, 0.0], [1.0, 1.0], (3000, 3000), "MAX_LOOKUP_POINTS"),
        (_smooth, [0.0, 0.0], [1.0, 1.0], (5.0, 5), "points must be integers"),
        (_smooth, [0.0, 0.0], [1.0, 1.0], (True, 5), "points must be integers"),
    ],
)
def test_tabulate_refuses_bad_input(evaluate, lower, upper, points, match) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the division by zero above
        with pytest.raises(InputError, match=match):
            tabulate(evaluate, lower, upper, points)
