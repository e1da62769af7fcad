"""Tests of hedgedyn/control/fuzzy_pid.py: the fuzzy-PID gain scheduler (paper section 4.4.1).

Oracles: the paper's universes and labels (section 4.4.1), Liu Jinkun's printed rule tables,
the analytic crossing point of the Gaussian partition, and the rule tables' own trends checked
on the inferred surfaces.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import raises

from hedgedyn.control.fuzzy_pid import (
    DKD_RANGE,
    DKI_RANGE,
    DKP_RANGE,
    KD_TABLE,
    KD_TABLE_PS,
    KI_TABLE,
    KP_TABLE,
    LABELS,
    FuzzyGainScheduler,
    default_fis_path,
    fuzzy_pid_fis,
    gaussian_partition,
)
from hedgedyn.fuzzy import read_fis, write_fis
from hedgedyn.fuzzy.fisio import fis_to_string

VALUE = {label: k - 3 for k, label in enumerate(LABELS)}  # NL = -3 ... PL = +3


def _num(table) -> np.ndarray:
    return np.array([[VALUE[c] for c in row] for row in table], dtype=float)


@pytest.fixture(scope="module")
def fis():
    return fuzzy_pid_fis()


def test_structure_matches_section_4_4_1(fis) -> None:
    assert fis.type == "mamdani" and len(fis.rules) == 49
    assert [v.range for v in fis.inputs] == [(-6.0, 6.0), (-3.0, 3.0)]
    assert [v.range for v in fis.outputs] == [DKP_RANGE, DKI_RANGE, DKD_RANGE]
    assert DKP_RANGE == (-3.0, 3.0) and DKI_RANGE == (-0.03, 0.03) and DKD_RANGE == (-0.6, 0.6)
    for v in (*fis.inputs, *fis.outputs):
        assert v.mf_names == ("NL", "NM", "NS", "ZE", "PS", "PM", "PL")
        assert all(mf.type == "gaussmf" for mf in v.mfs)


def test_tables_are_liu_jinkuns() -> None:
    # First rows as printed (NB->NL, ZO->ZE) in Liu Jinkun, "Advanced PID Control and MATLAB
    # Simulation"
    assert KP_TABLE[0] == ("PL", "PL", "PM", "PM", "PS", "ZE", "ZE")
    assert KI_TABLE[0] == ("NL", "NL", "NM", "NM", "NS", "ZE", "ZE")
    assert KD_TABLE[0] == ("PS", "NS", "NL", "NL", "NL", "NM", "PS")
    assert KD_TABLE[5] == ("PL", "NS", "PS", "PS", "PS", "PS", "PL")
    diff = np.argwhere(_num(KD_TABLE) != _num(KD_TABLE_PS))
    assert diff.tolist() == [[5, 1]]  # the one-cell variant: E = PM, EC = NM
    assert KD_TABLE_PS[5][1] == "PS"


def test_gaussian_partition_crosses_at_one_half() -> None:
    mfs = gaussian_partition((-6, 6))
    centres = [mf.params[1] for mf in mfs]
    np.testing.assert_allclose(centres, np.linspace(-6, 6, 7))
    for a, b in itertools.pairwise(mfs):
        mid = 0.5 * (a.params[1] + b.params[1])
        assert a(mid) == pytest.approx(0.5, rel=1e-14) and b(mid) == pytest.approx(0.5, rel=1e-14)
    assert mfs[0].params[0] == pytest.approx(2 / (2 * math.sqrt(2 * math.log(2))), rel=1e-15)


def test_rule_base_is_the_tables(fis) -> None:
    R = fis.rule_matrix()
    for k, table in enumerate((KP_TABLE, KI_TABLE, KD_TABLE)):
        idx = R[:, 2 + k].reshape(7, 7)
        np.testing.assert_array_equal(idx - 4, _num(table))
    np.testing.assert_array_equal(R[:, 0], np.repeat(np.arange(1, 8), 7))
    np.testing.assert_array_equal(R[:, 1], np.tile(np.arange(1, 8), 7))


CENTRES = np.array(np.meshgrid(np.linspace(-6, 6, 7), np.linspace(-3, 3, 7), indexing="ij"))


def test_surfaces_follow_the_tables_at_cell_centres(fis) -> None:
    """At the centre of each (E, EC) cell the inferred gain has the table's sign."""
    Y = fis.evaluate(CENTRES.reshape(2, -1).T).reshape(7, 7, 3)
    for k, table in enumerate((KP_TABLE, KI_TABLE, KD_TABLE)):
        T = _num(table)
        nz = T != 0
        assert np.array_equal(np.sign(Y[:, :, k])[nz], np.sign(T)[nz]), table
        assert np.corrcoef(T.ravel(), Y[:, :, k].ravel())[0, 1] > 0.98


def test_surface_trends_on_a_grid(fis) -> None:
    """Liu's tables: ΔKp falls with E and with EC, ΔKi rises with both (checked on the mean
    over the other input); |ΔKp| large when |E| large; ΔKd ~ 0 on the E = PS row."""
    E = np.linspace(-6, 6, 25)
    EC = np.linspace(-3, 3, 25)
    G = np.array(np.meshgrid(E, EC, indexing="ij")).reshape(2, -1).T
    Y = fis.evaluate(G).reshape(25, 25, 3)
    assert np.all(np.diff(Y[:, :, 0].mean(axis=1)) < 0)
    assert np.all(np.diff(Y[:, :, 0].mean(axis=0)) < 0)
    assert np.all(np.diff(Y[:, :, 1].mean(axis=1)) > 0)
    assert np.all(np.diff(Y[:, :, 1].mean(axis=0)) > 0)
    at = fis.evaluate([[-6, 0], [0, 0], [6, 0]])[:, 0]
    assert min(abs(at[0]), abs(at[2])) > 5 * abs(at[1])
    row_ps = fis.evaluate(np.column_stack([np.full(7, 2.0), np.linspace(-3, 3, 7)]))[:, 2]
    assert np.all(np.abs(row_ps) < 0.05 * DKD_RANGE[1])


def test_variant_changes_only_near_its_cell() -> None:
    a = fuzzy_pid_fis()
    b = fuzzy_pid_fis(kd_table=KD_TABLE_PS)
    ya, yb = a.evaluate([4.0, -2.0]), b.evaluate([4.0, -2.0])  # centre of (PM, NM)
    assert ya[2] < 0 < yb[2]
    np.testing.assert_array_equal(ya[:2], yb[:2])
    far = [-4.0, 2.0]
    assert a.evaluate(far)[2] == pytest.approx(b.evaluate(far)[2], abs=1e-9 * 0.6)


def test_user_tables_and_indices() -> None:
    flat = [[4] * 7 for _ in range(7)]  # all ZE as 1-based indices
    fis = fuzzy_pid_fis(kp_table=flat)
    X = np.random.default_rng(1).uniform([-6, -3], [6, 3], (20, 2))
    np.testing.assert_allclose(fis.evaluate(X)[:, 0], 0.0, atol=1e-12)
    with raises(ValueError, match=r"kp_table must be 7x7"):
        fuzzy_pid_fis(kp_table=flat[:6])
    with raises(ValueError, match=r"ki_table\[0\]\[0\] = 'XL'"):
        fuzzy_pid_fis(ki_table=[["XL"] * 7] * 7)
    nb = fuzzy_pid_fis(
        kp_table=[[c.replace("PL", "PB").replace("ZE", "ZO") for c in r] for r in KP_TABLE]
    )
    assert nb == fuzzy_pid_fis()


def test_shipped_fis_is_the_default(fis) -> None:
    path = default_fis_path()
    assert path.read_text() == fis_to_string(fis)
    assert read_fis(path) == fis


# ---------------------------------------------------------------------------- scheduler
def test_quantisation_rule_and_saturation(fis) -> None:
    s = FuzzyGainScheduler.from_error_bounds(e_max=0.05, ec_max=0.5)
    assert s.ke == pytest.approx(6 / 0.05) and s.kec == pytest.approx(3 / 0.5)
    q = s.quantise([0.025, 0.2, -1.0], [-0.25, 0.0, 9.0])
    np.testing.assert_allclose(q, [[3.0, -1.5], [6.0, 0.0], [-6.0, 3.0]])
    dk = s([0.025, 0.2, -1.0], [-0.25, 0.0, 9.0])
    np.testing.assert_allclose(dk, fis.evaluate(q), rtol=1e-15)
    assert dk.shape == (3, 3)


def test_backends_agree() -> None:
    rng = np.random.default_rng(2)
    e, ec = rng.normal(0, 0.05, 4), rng.normal(0, 0.5, 4)
    a = FuzzyGainScheduler.from_error_bounds([0.05, 0.04, 0.03, 0.02], 0.5)
    b = FuzzyGainScheduler(a.ke, a.kec, backend="casadi")
    np.testing.assert_allclose(b(e, ec), a(e, ec), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.casadi_function(4)(e, ec), a.evaluate_numpy(e, ec), atol=1e-15)


def test_scheduler_with_a_users_fis(tmp_path) -> None:
    p = write_fis(fuzzy_pid_fis(kd_table=KD_TABLE_PS), tmp_path / "mine.fis")
    s = FuzzyGainScheduler(120.0, 6.0, fis=read_fis(p))
    assert s([4.0 / 120.0], [-2.0 / 6.0])[0, 2] > 0  # the variant's PS cell


def test_scheduler_bad_input() -> None:
    s = FuzzyGainScheduler(100.0, 5.0)
    with raises(ValueError, match=r"ec\[1\] = nan"):
        s([0.0, 0.1], [0.0, np.nan])
    with raises(ValueError, match=r"same length"):
        s([0.0, 0.1], [0.0])
    with raises(ValueError, match=r"ke must be a positive"):
        FuzzyGainScheduler(-1.0, 5.0)
    with raises(ValueError, match=r"ke has 2 entries but 3 joints"):
        FuzzyGainScheduler((1.0, 2.0), 5.0)([0, 0, 0], [0, 0, 0])
    with raises(ValueError, match=r"2 inputs \(E, EC\) and 3 outputs"):
        FuzzyGainScheduler(
            1.0,
            1.0,
            fis=read_fis(default_fis_path()).__class__(
                "one", "mamdani", fuzzy_pid_fis().inputs, fuzzy_pid_fis().outputs[:1], ()
            ),
        )
    with raises(ValueError, match=r"backend"):
        FuzzyGainScheduler(1.0, 1.0, backend="gpu")


def test_scheduler_calls_one_fis_per_joint() -> None:
    # The 4-joint schedule holds one call node per joint, not four inlined 49-rule systems.
    s = FuzzyGainScheduler.from_error_bounds([0.05, 0.04, 0.03, 0.02], 0.5)
    f = s.casadi_function(4)
    assert f.n_instructions() < 200
    rng = np.random.default_rng(7)
    e, ec = rng.normal(0, 0.05, 4), rng.normal(0, 0.5, 4)
    np.testing.assert_allclose(np.asarray(f(e, ec)), s.evaluate_numpy(e, ec), atol=1e-15)
    j = FuzzyGainScheduler(s.ke, s.kec, backend="casadi-jit")
    np.testing.assert_allclose(j(e, ec), s.evaluate_numpy(e, ec), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("method", ["linear", "bspline"])
def test_lookup_schedule_interpolates_the_fis_table(method: str) -> None:
    # The scheduler's lookup form: quantise and saturate, then the FIS's own table of that
    # method, per joint; and its error against exact inference stays within the table's
    # measured maximum (a fraction of each increment's range).
    sched = FuzzyGainScheduler.from_error_bounds(np.full(2, 0.01), np.full(2, 0.05))
    f = sched.casadi_function(2, lookup=True, lookup_method=method)
    table = sched.fis.to_lookup(method=method)
    rng = np.random.default_rng(11)
    ranges = np.array([v.range[1] - v.range[0] for v in sched.fis.outputs])
    for _ in range(50):
        e, ec = rng.normal(0, 0.01, 2), rng.normal(0, 0.05, 2)
        got = np.asarray(f(e, ec))
        Q = sched.quantise(e, ec)
        np.testing.assert_allclose(got, np.asarray(table.map(2)(Q.T)).T, atol=1e-12)
        exact = sched.fis.evaluate(Q)  # the oracle: exact inference
        # the documented bounds of the 97 x 97 tables (max_error is the check grid's maximum,
        # a lower bound of the true one: the bounds carry 25 % margin over it)
        bound = {"linear": [0.0030, 0.0030, 0.0068], "bspline": [0.0022, 0.0022, 0.0059]}
        assert np.all(np.abs(got - exact) / ranges <= 1.25 * np.array(bound[method]))


def test_lookup_method_is_checked() -> None:
    sched = FuzzyGainScheduler.from_error_bounds(np.full(2, 0.01), np.full(2, 0.05))
    with raises(ValueError, match="lookup_method must be 'linear' or 'bspline'"):
        sched.casadi_function(2, lookup=True, lookup_method="cubic")
