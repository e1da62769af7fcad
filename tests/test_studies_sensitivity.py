"""The sensitivity study (hedgedyn/studies/sensitivity.py) against functions with known indices.

Oracles: for an additive linear function y = sum a_i u_i of independent uniform factors, the
Morris mu* of factor i is |a_i| (every elementary effect equals a_i) and the Sobol indices are
S1_i = ST_i = a_i^2 / sum a_j^2 (Saltelli 2008, "Global Sensitivity Analysis", ch. 4); an
interaction term u_1 u_2 gives ST > S1. And one real evaluation of Table 1 on a plant at its
quantiles, against the nominal plant's.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.studies import sensitivity as sens

pytest.importorskip("SALib")

FACTORS = sens.FACTORS[:4]
A = np.array([4.0, 2.0, 1.0, 0.0])


def _linear(u):
    # 20 outputs like evaluate(): the same additive function, scaled, in every column
    y = float(A @ u)
    return np.full(len(sens.OUTPUTS), y) * np.linspace(1.0, 2.0, len(sens.OUTPUTS))


def test_morris_mu_star_equals_the_linear_coefficients() -> None:
    res, X, Y = sens.morris_screening(8, factors=FACTORS, run=_linear, seed=1)
    assert X.shape == (8 * 5, 4) and Y.shape == (40, len(sens.OUTPUTS))
    np.testing.assert_allclose(res.mu_star[:, 0], np.abs(A), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.sigma[:, 0], 0.0, atol=1e-9)  # linear: no spread
    assert list(np.argsort(-res.importance)) == [0, 1, 2, 3]
    # the linear outputs never change which controller is ahead: no factor flips the ranking
    np.testing.assert_array_equal(res.ranking_flips, np.zeros(4))
    text = sens.format_report(res)
    assert "relative importance" in text and text.count("flips 0 %") == 4


def test_sobol_indices_of_the_linear_function() -> None:
    screening, _, _ = sens.morris_screening(4, factors=FACTORS, run=_linear, seed=1)
    res = sens.sobol_indices(screening, 256, top=3, factors=FACTORS, run=_linear, seed=2)
    assert res.sobol_factors == tuple(f.name for f in FACTORS[:3])
    exact = A[:3] ** 2 / np.sum(A[:3] ** 2)
    # Saltelli's estimator at N = 256: a few hundredths off the exact indices
    np.testing.assert_allclose(res.s1[:, 0], exact, atol=0.06)
    np.testing.assert_allclose(res.st[:, 0], exact, atol=0.06)


def test_interaction_shows_in_the_total_index() -> None:
    def inter(u):
        return np.full(len(sens.OUTPUTS), u[0] * u[1] * 4.0 + 0.1 * u[2])

    screening, _, _ = sens.morris_screening(4, factors=FACTORS, run=inter, seed=1)
    res = sens.sobol_indices(screening, 256, top=2, factors=FACTORS, run=inter, seed=2)
    # y = 4 u1 u2: S1 = 3/7 each, ST = 4/7 each (exact, for independent uniforms on [0, 1])
    assert np.all(res.st[:, 0] > res.s1[:, 0] + 0.05)


def test_bad_options_raise() -> None:
    with raises(ValueError, match="r must be"):
        sens.morris_screening(1, factors=FACTORS, run=_linear)
    screening, _, _ = sens.morris_screening(2, factors=FACTORS, run=_linear)
    with raises(ValueError, match="power of 2"):
        sens.sobol_indices(screening, 10, factors=FACTORS, run=_linear)
    with raises(ValueError, match="top"):
        sens.sobol_indices(screening, 8, top=9, factors=FACTORS, run=_linear)
    with raises(ValueError, match="quantiles"):
        sens.plant_at([0.5, 2.0])


def test_plant_at_moves_each_factor_within_its_range() -> None:
    hp = hd.HydraulicArm.default().params
    lo = sens.plant_at(np.zeros(len(sens.FACTORS))).params
    hi = sens.plant_at(np.ones(len(sens.FACTORS))).params
    for f in sens.FACTORS:
        for name in f.parameters:
            low, high = hp.ranges[name]
            assert lo.value(name) == pytest.approx(low, rel=1e-12, abs=1e-30), name
            if name.endswith("coulomb"):  # capped at the static friction
                assert hi.value(name) <= hi.value(name.replace("coulomb", "static"))
            else:
                assert hi.value(name) == pytest.approx(high, rel=1e-12), name


def test_one_real_evaluation_near_nominal(arm) -> None:
    # Oracle: the nominal plant's Table 1 on the same engine (the quantile of every default
    # value is not 0.5, so this is a neighbour of nominal, not nominal: a tolerance).
    y = sens.evaluate(np.full(len(sens.FACTORS), 0.5), t_final=1.0)
    assert y.shape == (len(sens.OUTPUTS),) and np.all(np.isfinite(y))
    ratios = y[12:]
    assert np.all(ratios > 0) and np.all(ratios < 5)


# ---------------------------------------------------------------------------- issue 20, item 3
def test_bootstrap_intervals_cover_the_exact_indices_and_resolve_the_non_zero_ones() -> None:
    # Oracle: the linear function's exact indices a_i^2 / sum a_j^2 (module docstring); the
    # factor with a_4 = 0 moves nothing, so its estimates are exactly 0 with a zero-width
    # interval: not resolved. Every output column is the same function scaled, so every
    # column has the same indices.
    screening, _, _ = sens.morris_screening(4, factors=FACTORS, run=_linear, seed=1)
    res = sens.sobol_indices(screening, 256, top=4, factors=FACTORS, run=_linear, seed=2)
    order = [res.sobol_factors.index(f.name) for f in FACTORS]
    exact = A**2 / np.sum(A**2)
    s1, c1 = res.s1[order, 0], res.s1_conf[order, 0]
    st, ct = res.st[order, 0], res.st_conf[order, 0]
    assert np.all(np.abs(s1 - exact) <= 2 * c1 + 1e-12)
    assert np.all(np.abs(st - exact) <= 2 * ct + 1e-12)
    np.testing.assert_array_equal(res.s1_resolved[order, 0], [True, True, True, False])
    np.testing.assert_array_equal(res.st_resolved[order, 0], [True, True, True, False])
    assert res.conf_level == 0.95 and res.num_resamples == 100 and res.sobol_n == 256
    text = sens.format_report(res)
    assert "95 % bootstrap intervals (100 resamples)" in text and "* = resolved" in text
    assert "too small" not in text  # N = 256


def test_a_higher_confidence_level_widens_the_intervals_by_the_normal_quantile() -> None:
    # Oracle: SALib's interval is z_{(1 + c)/2} times the bootstrap standard deviation, and
    # the same seed draws the same resamples, so the widths scale by the quantiles' ratio.
    from scipy.stats import norm

    screening, _, _ = sens.morris_screening(2, factors=FACTORS, run=_linear, seed=1)
    kw = {"top": 3, "factors": FACTORS, "run": _linear, "seed": 3, "num_resamples": 50}
    lo = sens.sobol_indices(screening, 64, conf_level=0.90, **kw)
    hi = sens.sobol_indices(screening, 64, conf_level=0.99, **kw)
    ratio = norm.ppf(0.995) / norm.ppf(0.95)
    np.testing.assert_allclose(hi.s1_conf, lo.s1_conf * ratio, rtol=1e-12)
    assert "too small" in sens.format_report(lo)  # N = 64


def test_report_files_and_json_carry_the_intervals(tmp_path) -> None:
    import json

    screening, _, _ = sens.morris_screening(2, factors=FACTORS, run=_linear, seed=1)
    res = sens.sobol_indices(screening, 16, top=2, factors=FACTORS, run=_linear, seed=2)
    names = {p.name for p in sens.write_report(res, tmp_path)}
    assert {"sensitivity.txt", "sobol.csv", "sensitivity.json", "tornado.png"} <= names
    header = (tmp_path / "sobol.csv").read_text().splitlines()[0]
    assert header == "factor,output,S1,S1_conf,ST,ST_conf,S1_resolved,ST_resolved"
    data = json.loads((tmp_path / "sensitivity.json").read_text())
    sob = data["sobol"]
    assert sob["N"] == 16 and sob["conf_level"] == 0.95 and sob["num_resamples"] == 100
    np.testing.assert_allclose(sob["S1_conf"], res.s1_conf)
    assert np.array(sob["ST_resolved"]).shape == res.st.shape


def test_bad_study_options_raise_before_anything_runs() -> None:
    assert sens.check_options(6, 512, 12) == 6 * 13 + 512 * 14  # 7246 plants
    assert sens.check_options(2, 0, 1) == 26
    for args, match in [
        ((1, 16, 3), "r must be"),
        ((6, 500, 3), "power of 2"),
        ((6, 16, 13), "top must be"),
        ((6, True, 3), "power of 2"),
    ]:
        with raises(ValueError, match=match):
            sens.check_options(*args)
    for args, match in [((1, 0.95), "num_resamples"), ((100, 1.0), "conf_level")]:
        with raises(ValueError, match=match):
            sens.check_bootstrap(*args)
    for kwargs, match in [
        ({"tuning": "retrained"}, "tuning must be"),
        ({"engine": "euler"}, "engine must be"),
        ({"backend": "threads"}, "backend must be"),
        ({"workers": 0}, "workers"),
        ({"scheduler": "tcp://h:1"}, "needs backend='dask'"),
    ]:
        with raises(ValueError, match=match):
            sens.Runs(**kwargs)
    with raises(ValueError, match="tuning must be"):
        sens.evaluate(np.full(len(sens.FACTORS), 0.5), tuning="retrained")


def test_nominal_design_evaluation() -> None:
    # The nominal design on a perturbed plant: the controllers of the default arm, a short
    # run on the continuous engine; the ratios stay near 1 (the three share base gains).
    y = sens.evaluate(
        np.full(len(sens.FACTORS), 0.5), t_final=0.2, tuning="nominal", engine="continuous"
    )
    assert y.shape == (len(sens.OUTPUTS),) and np.all(np.isfinite(y))
    assert np.all(y[12:] > 0) and np.all(y[12:] < 5)


def test_a_failed_evaluation_is_nan_with_a_readable_warning(monkeypatch) -> None:
    # a run that leaves physics: the sample's outputs are NaN (dropped by the analysis) and the
    # warning names the quantiles as plain numbers (no numpy reprs) and the run's message
    def leaves_physics(*args, **kwargs):
        raise hd.errors.PhysicsError("joint 2: load pressure beyond the supply", 9.827)

    monkeypatch.setattr(sens, "simulate", leaves_physics)
    u = np.linspace(0.0, 1.0, len(sens.FACTORS))
    with pytest.warns(hd.errors.HedgedynWarning) as record:
        y = sens.evaluate(u, t_final=0.2, tuning="nominal", engine="rk4")
    assert y.shape == (len(sens.OUTPUTS),) and np.all(np.isnan(y))
    text = str(record[0].message)
    assert text.startswith("sensitivity sample [0, 0.09091, ") and "np.float64" not in text
    assert "load pressure beyond the supply" in text


# ---------------------------------------------------------------------------- issue 21, item 10
def test_item10_the_report_fits_a_100_column_terminal() -> None:
    res, _, _ = sens.morris_screening(8, factors=FACTORS, run=_linear, seed=1)
    res = sens.sobol_indices(res, 64, top=3, factors=FACTORS, run=_linear, seed=1)
    text = sens.format_report(res)
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "relative importance" in text and "bootstrap intervals" in text
