"""Tests of the ANFIS network (hedgedyn/anfis/network.py): layers, CasADi twin, persistence.

Oracles: scikit-fuzzy's membership functions and a rule-by-rule loop of the seed paper's
Eq. (18)-(23) written here, MATLAB's ``genparam`` formulas for the grid initialisation
(Fuzzy Logic Toolbox, ``genfis1``), and exact JSON round trips.
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
import skfuzzy
from conftest import raises

from hedgedyn.anfis import Anfis
from hedgedyn.anfis.jang import example1_data
from hedgedyn.fuzzy import Fis, MembershipFunction, Rule, Variable, read_fis, write_fis

# Forward-pass values are sums of O(1) products: compare at 1e-12 relative.
RTOL = 1e-12


def _mixed_net(seed: int = 0) -> Anfis:
    """Two inputs (gaussmf, gbellmf), 3 x 2 MFs, random consequents."""
    rng = np.random.default_rng(seed)
    net = Anfis.grid(2, [3, 2], [[-1.0, 2.0], [0.0, 5.0]], mf=["gaussmf", "gbellmf"])
    prem = net.premise_parameters
    prem[0][:, 0] *= 1.0 + 0.2 * rng.standard_normal(3)
    prem[1][:, 1] = [1.3, 2.7]  # non-integer bell exponents
    return Anfis(net.mf_types, prem, net.rules, rng.standard_normal((net.n_rules, 3)))


def _loop_forward(net: Anfis, X: np.ndarray) -> np.ndarray:
    """Eq. (18)-(23) rule by rule with scikit-fuzzy's MFs: the independent oracle."""
    prem = net.premise_parameters
    cons = net.consequents
    out = np.empty(X.shape[0])
    for n, x in enumerate(X):
        w = np.empty(net.n_rules)
        f = np.empty(net.n_rules)
        for r, mfs in enumerate(net.rules):
            w[r] = 1.0
            for i, j in enumerate(mfs):
                p = prem[i][j]
                if net.mf_types[i] == "gaussmf":
                    mu = skfuzzy.gaussmf(np.array([x[i]]), p[1], p[0])[0]
                else:
                    mu = skfuzzy.gbellmf(np.array([x[i]]), p[0], p[1], p[2])[0]
                w[r] *= mu  # Eq. (20)
            f[r] = cons[r, :-1] @ x + cons[r, -1]  # Eq. (22)
        out[n] = (w @ f) / w.sum()  # Eq. (21) and (23)
    return out


def test_grid_paper_structure_has_49_rules() -> None:
    # Seed paper section 4.4.2: two inputs (e, ec), 7 Gaussian MFs each, 7^2 = 49 rules,
    # 3 consequent parameters per rule (Eq. 22).
    net = Anfis.grid(2, 7, [[-6.0, 6.0], [-3.0, 3.0]], mf="gaussmf")
    assert net.n_rules == 49
    assert net.n_premise_parameters == 2 * 7 * 2
    assert net.consequents.shape == (49, 3)
    # genfis1's rule order: the last input varies fastest.
    assert net.rules[:8].tolist() == [[0, j] for j in range(7)] + [[1, 0]]


@pytest.mark.parametrize("mf", ["gaussmf", "gbellmf"])
def test_grid_initialisation_matches_matlab_genparam(mf: str) -> None:
    lo, hi, m = -10.0, 10.0, 4
    net = Anfis.grid(1, m, [[lo, hi]], mf=mf)
    p = net.premise_parameters[0]
    half = (hi - lo) / 2 / (m - 1)  # MATLAB genparam: a = range/2/(mf_n - 1)
    np.testing.assert_allclose(p[:, -1], np.linspace(lo, hi, m), rtol=0, atol=1e-15)
    if mf == "gaussmf":
        np.testing.assert_allclose(p[:, 0], half / np.sqrt(2 * np.log(2)), rtol=1e-15)
    else:
        np.testing.assert_allclose(p[:, :2], np.tile([half, 2.0], (m, 1)), rtol=1e-15)
    # Consequence of that choice: neighbouring MFs cross at grade 0.5 half-way.
    mid = (p[0, -1] + p[1, -1]) / 2
    grades = net.membership(np.array([[mid]]))[0][0]
    np.testing.assert_allclose(grades[:2], [0.5, 0.5], rtol=1e-14)


def test_forward_pass_matches_rule_by_rule_oracle() -> None:
    net = _mixed_net()
    X = np.random.default_rng(1).uniform([-1.5, -1.0], [2.5, 6.0], size=(40, 2))
    np.testing.assert_allclose(net.predict(X), _loop_forward(net, X), rtol=RTOL, atol=1e-13)
    # Layer 3 sums to one (Eq. 21); the single-sample call returns a float.
    np.testing.assert_allclose(net.firing_strengths(X).sum(axis=1), 1.0, rtol=1e-14)
    assert net.predict(X[0]) == pytest.approx(net.predict(X[:1])[0], rel=1e-15)


def test_unnormalised_strengths_are_products_of_grades() -> None:
    net = _mixed_net()
    X = np.array([[0.3, 1.7], [1.9, 4.2]])
    mu0, mu1 = net.membership(X)
    w = net.firing_strengths(X, normalized=False)
    expected = np.einsum("na,nb->nab", mu0, mu1).reshape(2, -1)  # Eq. (20), genfis1 order
    np.testing.assert_allclose(w, expected, rtol=1e-14)


def test_far_input_gives_finite_output_of_the_dominant_rule() -> None:
    # At x = 1e3 every Gaussian grade underflows to 0 in double precision, so Eq. (21)
    # would be 0/0; the log-domain normalisation returns the rule that fires most.
    net = Anfis.grid(1, 3, [[0.0, 1.0]], mf="gaussmf")
    net = Anfis(
        net.mf_types, net.premise_parameters, net.rules, [[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]]
    )
    x = np.array([[1e3]])
    assert np.all(net.membership(x)[0] == 0.0)
    assert net.predict(x)[0] == 3.0


def test_paper_eq19_sigma_is_sqrt2_times_matlab_sigma() -> None:
    # Eq. (19) prints exp(-(x-c)^2/sigma^2); MATLAB's gaussmf is exp(-(x-c)^2/(2 sigma^2)).
    # The same curve needs sigma_paper = sqrt(2) sigma_matlab (a documented inconsistency).
    x = np.linspace(-3, 3, 13)
    sigma_matlab, c = 0.7, 0.4
    net = Anfis(["gaussmf"], [[[sigma_matlab, c]]], [[0]], [[0.0, 1.0]])
    grades = net.membership(x[:, None])[0][:, 0]
    sigma_paper = np.sqrt(2) * sigma_matlab
    np.testing.assert_allclose(grades, np.exp(-((x - c) ** 2) / sigma_paper**2), rtol=1e-14)
    assert not np.allclose(grades, np.exp(-((x - c) ** 2) / sigma_matlab**2))


@pytest.mark.parametrize("seed", [0, 1])
def test_casadi_expression_equals_numpy_forward(seed: int) -> None:
    net = _mixed_net(seed)
    X = np.random.default_rng(seed + 10).uniform([-2, -1], [3, 6], size=(25, 2))
    f = net.to_casadi()
    batch = np.asarray(f.map(X.shape[0])(X.T)).ravel()
    np.testing.assert_allclose(batch, net.predict(X), rtol=RTOL, atol=1e-13)
    # Inside a CasADi graph (MX), with AD: the derivative matches central differences.
    x = ca.MX.sym("x", 2)
    y = net.casadi_expression(x)
    jac = ca.Function("j", [x], [ca.jacobian(y, x)])
    x0, h = X[0], 1e-6
    fd = [(net.predict(x0 + h * e) - net.predict(x0 - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(np.asarray(jac(x0)).ravel(), fd, rtol=1e-6, atol=1e-8)


def test_casadi_zero_order_and_gauss_only() -> None:
    net0 = Anfis.grid(3, 2, [[0, 1]] * 3, mf="gaussmf", order=0)
    net0 = Anfis(net0.mf_types, net0.premise_parameters, net0.rules, np.arange(8.0)[:, None])
    X = np.random.default_rng(3).uniform(0, 1, size=(10, 3))
    out = np.asarray(net0.to_casadi().map(10)(X.T)).ravel()
    np.testing.assert_allclose(out, net0.predict(X), rtol=RTOL)


def test_json_roundtrip_is_exact(tmp_path) -> None:
    net = _mixed_net()
    path = tmp_path / "net.json"
    net.save(path)
    back = Anfis.load(path)
    assert back.to_dict() == net.to_dict()
    X = np.random.default_rng(2).uniform(-1, 5, size=(30, 2))
    assert np.array_equal(back.predict(X), net.predict(X))  # bit-for-bit
    assert [p.name for p in tmp_path.iterdir()] == ["net.json"]  # no temporary left behind
    # Overwriting goes through os.replace as well.
    net.save(path)
    assert json.loads(path.read_text())["format"] == "hedgedyn.anfis"


def test_load_rejects_other_formats(tmp_path) -> None:
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"format": "something-else"}))
    with raises(ValueError, match=r"hedgedyn\.anfis"):
        Anfis.load(path)
    d = _mixed_net().to_dict()
    d["version"] = 99
    with raises(ValueError, match="version"):
        Anfis.from_dict(d)


def test_properties_are_copies() -> None:
    net = _mixed_net()
    before = net.predict(np.array([[0.1, 0.2]]))
    net.premise_parameters[0][:] = 99.0
    net.consequents[:] = 99.0
    assert np.array_equal(net.predict(np.array([[0.1, 0.2]])), before)


@pytest.mark.parametrize(
    ("X", "exc", "match"),
    [
        (np.zeros((3, 3)), ValueError, r"shape \(N, 2\)"),
        (np.zeros((0, 2)), ValueError, "empty"),
        (np.array([[0.0, np.nan]]), ValueError, "non-finite value nan at row 0, column 1"),
        (np.array([[np.inf, 0.0]]), ValueError, "non-finite value inf"),
        ([["a", "b"]], TypeError, "real numbers"),
    ],
)
def test_predict_rejects_bad_inputs(X, exc, match) -> None:
    with raises(exc, match=match):
        _mixed_net().predict(X)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_inputs": 2, "n_mfs": 3, "ranges": [[0, 1], [2, 2]]}, "min < max"),
        ({"n_inputs": 2, "n_mfs": 1, "ranges": [[0, 1], [0, 1]]}, ">= 2"),
        ({"n_inputs": 2, "n_mfs": 3, "ranges": [[0, 1]]}, "shape"),
        ({"n_inputs": 1, "n_mfs": 3, "ranges": [[0, 1]], "mf": "trimf"}, "not supported"),
        ({"n_inputs": 1, "n_mfs": 3, "ranges": [[0, 1]], "order": 2}, "order"),
        ({"n_inputs": 0, "n_mfs": 3, "ranges": [[0, 1]]}, "n_inputs"),
    ],
)
def test_grid_rejects_bad_arguments(kwargs, match) -> None:
    with raises(ValueError, match=match):
        Anfis.grid(**kwargs)


def test_constructor_rejects_degenerate_parameters() -> None:
    with raises(ValueError, match="sigma must be nonzero"):
        Anfis(["gaussmf"], [[[0.0, 1.0]]], [[0]], [[0.0, 0.0]])
    with raises(ValueError, match="b must be positive"):
        Anfis(["gbellmf"], [[[1.0, -1.0, 0.0]]], [[0]], [[0.0, 0.0]])
    with raises(ValueError, match=r"rules\[:, 0\] must lie in 0..0"):
        Anfis(["gaussmf"], [[[1.0, 1.0]]], [[1]], [[0.0, 0.0]])
    with raises(ValueError, match="consequents must have shape"):
        Anfis(["gaussmf"], [[[1.0, 1.0]]], [[0]], [[0.0, 0.0, 0.0]])
    with raises(ValueError, match="finite"):
        Anfis(["gaussmf"], [[[1.0, np.nan]]], [[0]], [[0.0, 0.0]])


# ---------------------------------------------------------------- MATLAB .fis


@pytest.mark.parametrize("kind", ["gbellmf", "gaussmf", "mixed", "order0"])
def test_to_fis_write_read_evaluates_like_the_network(kind: str, tmp_path) -> None:
    # The .fis is evaluated by hedgedyn.fuzzy (an independent MATLAB-compatible
    # implementation: direct Eq. 21 division, its own MF code), after a text round trip.
    if kind == "mixed":
        net = _mixed_net()
    elif kind == "order0":
        net = Anfis.grid(2, 3, [[-10, 10], [-10, 10]], mf="gaussmf", order=0)
    else:
        net = Anfis.grid(2, 4, [[-10, 10], [-10, 10]], mf=kind)
    if kind != "mixed":
        X, z = example1_data()
        # Trained, irregular parameters. The hybrid rule keeps them well conditioned; a
        # converged default fit can reach consequents of 1e8 that cancel (Gaussian Example 1,
        # see the theory page), where any two correct evaluators differ by eps times that.
        net.fit(X, z, epochs=20, initial_step=0.2, method="hybrid")
    path = write_fis(net.to_fis("trained"), tmp_path / "trained.fis")
    fis = read_fis(path)
    assert (fis.type, fis.and_method, fis.defuzzification_method) == ("sugeno", "prod", "wtaver")
    Xe = np.random.default_rng(5).uniform(-12, 12, size=(300, 2))
    np.testing.assert_allclose(fis.evaluate(Xe)[:, 0], net.predict(Xe), rtol=1e-12, atol=1e-14)
    back = Anfis.from_fis(fis)
    assert back.to_dict() == net.to_dict()


def test_fis_linear_output_uses_matlab_coefficient_order() -> None:
    net = Anfis(["gaussmf", "gaussmf"], [[[1.0, 0.0]], [[1.0, 0.0]]], [[0, 0]], [[2.0, 3.0, 5.0]])
    mf = net.to_fis().outputs[0].mfs[0]
    assert (mf.type, mf.params) == ("linear", (2.0, 3.0, 5.0))  # [p1 p2 r]
    assert net.predict(np.array([1.0, 10.0])) == pytest.approx(2.0 + 30.0 + 5.0, rel=1e-15)


def _fis(**overrides) -> Fis:
    gauss = MembershipFunction("a", "gaussmf", (1.0, 0.0))
    fields = {
        "inputs": (Variable("x", (-1.0, 1.0), (gauss,)),),
        "outputs": (Variable("y", (0.0, 1.0), (MembershipFunction("o", "linear", (1.0, 0.0)),)),),
        "rules": (Rule((1.0,), (1.0,)),),
        "and_method": "prod",
    }
    fields.update(overrides)
    return Fis("f", "sugeno", **fields)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"and_method": "min"}, "AndMethod"),
        ({"rules": (Rule((1.0,), (1.0,), 0.5),)}, "weight 1"),
        ({"rules": (Rule((-1.0,), (1.0,)),)}, "no NOT"),
        (
            {
                "inputs": (
                    Variable("x", (-1.0, 1.0), (MembershipFunction("t", "trimf", (0, 1, 2)),)),
                )
            },
            "only gaussmf",
        ),
    ],
)
def test_from_fis_rejects_what_anfis_cannot_represent(overrides, match) -> None:
    assert Anfis.from_fis(_fis()).n_rules == 1  # the unmodified system is accepted
    with raises(ValueError, match=match):
        Anfis.from_fis(_fis(**overrides))


# ---------------------------------------------------------------- parameters


def test_premise_vector_is_the_per_input_tables_flattened() -> None:
    # Documented layout: input by input, MF by MF, MATLAB's order within an MF.
    net = _mixed_net()
    expected = np.concatenate([p.ravel() for p in net.premise_parameters])
    assert np.array_equal(net.premise_vector, expected)
    assert net.n_premise_parameters == expected.size == 3 * 2 + 2 * 3


def test_set_parameters_validates_and_replaces() -> None:
    net = _mixed_net()
    theta, cons = net.premise_vector, net.consequents
    theta2 = theta * 1.1
    net.set_parameters(theta2, cons + 1.0, output_range=(-2.0, 3.0))
    assert np.array_equal(net.premise_vector, theta2)
    assert np.array_equal(net.consequents, cons + 1.0)
    assert net.output_range == (-2.0, 3.0)
    # Rule-by-rule oracle still agrees after the replacement.
    X = np.random.default_rng(4).uniform([-1, 0], [2, 5], size=(10, 2))
    np.testing.assert_allclose(net.predict(X), _loop_forward(net, X), rtol=RTOL, atol=1e-13)
    bad_b = theta.copy()
    bad_b[6 + 1] = -1.0  # first gbellmf's b (after the 3 gaussmf of input 0)
    with pytest.raises(ValueError, match="b must be positive"):
        net.set_parameters(bad_b, cons)
    with pytest.raises(FloatingPointError, match="finite"):
        net.set_parameters(np.full_like(theta, np.nan), cons)
    with pytest.raises(ValueError, match="shape"):
        net.set_parameters(theta[:-1], cons)
    assert np.array_equal(net.premise_vector, theta2)  # untouched by the failed calls


def test_network_pickles_exactly() -> None:
    # scikit-learn persists estimators with pickle; the network must survive it bit-for-bit.
    import pickle

    net = _mixed_net()
    back = pickle.loads(pickle.dumps(net))
    X = np.random.default_rng(6).uniform(-1, 5, size=(20, 2))
    assert np.array_equal(back.predict(X), net.predict(X))


# ---------------------------------------------------------------- size guard


def test_grid_size_guard_refuses_before_allocating() -> None:
    # Issue 15: Anfis.grid(10, 7, ...) has 7**10 = 282,475,249 rules and used to be killed
    # by the kernel at 24 GB. The count is known before anything is allocated; the error
    # gives it, the limit and a memory estimate (here: the incidence matrix alone is
    # 2 * 7**10 * 70 * 8 B = 316 GB).
    from hedgedyn.anfis import MAX_GRID_RULES, grid_memory_estimate

    with pytest.raises(ValueError, match=r"282,475,249 rules") as info:
        Anfis.grid(10, 7, [[0.0, 1.0]] * 10)
    msg = str(info.value)
    assert "max_rules=10,000" in msg and "TB" in msg
    assert grid_memory_estimate([7] * 10) > 2 * 7**10 * 70 * 8
    # Just at the limit it builds; one rule more needs the explicit opt-in.
    assert MAX_GRID_RULES == 10_000
    assert Anfis.grid(4, 10, [[0.0, 1.0]] * 4).n_rules == 10_000
    with pytest.raises(ValueError, match="10,240 rules"):
        Anfis.grid(2, [10, 1024], [[0.0, 1.0]] * 2)
    assert Anfis.grid(2, [10, 1024], [[0.0, 1.0]] * 2, max_rules=10_240).n_rules == 10_240
    with pytest.raises(ValueError, match="max_rules"):
        Anfis.grid(2, 2, [[0.0, 1.0]] * 2, max_rules=0)


def test_grid_memory_estimate_counts_the_arrays() -> None:
    # Oracle: the arrays listed in the docstring, counted by hand for 2 inputs x 7 MFs
    # (the paper's 49 rules), first order: rules 49*2, consequents 49*3, incidence and its
    # transpose 2*49*14 float64; per sample 49*(3+2) float64.
    from hedgedyn.anfis import grid_memory_estimate

    net = 8 * (49 * 2 + 49 * 3 + 2 * 49 * 14)
    assert grid_memory_estimate([7, 7]) == net
    assert grid_memory_estimate([7, 7], n_samples=100) == net + 8 * 100 * 49 * 5


# ---------------------------------------------------------------- persistence errors


def test_save_goes_through_the_output_helper(tmp_path) -> None:
    import os

    old = os.umask(0o022)
    try:
        (tmp_path / "sub").mkdir()  # the folder must exist: no folder is made by mistake
        path = tmp_path / "sub" / "net.json"
        _mixed_net().save(path)
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == 0o644  # from the umask, not mkstemp's 0600
    with pytest.raises(ValueError, match=r"cannot write '.*sub'") as info:
        _mixed_net().save(tmp_path / "sub")  # a directory: the user's path in the error
    assert ".tmp" not in str(info.value)
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["net.json"]


def test_load_reports_bad_files_with_their_name(tmp_path) -> None:
    from hedgedyn.errors import DataNotFoundError, InputError

    good = tmp_path / "net.json"
    _mixed_net().save(good)
    text = good.read_text()
    truncated = tmp_path / "truncated.json"
    truncated.write_text(text[: len(text) // 2])
    with pytest.raises(InputError, match=r"truncated\.json.*not valid JSON.*line \d+"):
        Anfis.load(truncated)
    with pytest.raises(DataNotFoundError, match=r"missing\.json.*does not exist"):
        Anfis.load(tmp_path / "missing.json")
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"format": "\xe9"}')
    with pytest.raises(InputError, match=r"latin\.json.*not UTF-8"):
        Anfis.load(latin)
    d = json.loads(text)
    del d["rules"]
    lacking = tmp_path / "lacking.json"
    lacking.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"lacking\.json.*lacks \['rules'\]"):
        Anfis.load(lacking)
    d = json.loads(text)
    d["mf_params"] = 3
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"odd\.json"):
        Anfis.load(odd)


# ---------------------------------------------------------------------------- issue 16, item 12
def test_item12_load_of_truncated_json_is_a_hedgedyn_error_naming_the_file(tmp_path) -> None:
    from hedgedyn.errors import HedgedynError

    good = tmp_path / "net.json"
    _mixed_net().save(good)
    for cut in (1, len(good.read_text()) // 3, len(good.read_text()) - 2):
        bad = tmp_path / f"cut{cut}.json"
        bad.write_text(good.read_text()[:cut])
        with pytest.raises(ValueError) as info:  # before: a raw json.JSONDecodeError
            Anfis.load(bad)
        assert isinstance(info.value, HedgedynError)
        assert not isinstance(info.value, json.JSONDecodeError)
        assert str(bad) in str(info.value) and "not valid JSON" in str(info.value)
