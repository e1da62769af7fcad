"""Tests of Table 1's controllers as the paper configures them (hedgedyn/paper/controllers.py).

Oracles: the fuzzy PID's defining property K = K0 + dK (section 4.4.1) recomputed from the
fuzzy system directly, and the paper's settings (1 ms, the valves' rated voltage, one base
gain set for all three).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.control import PID
from hedgedyn.control.fuzzy_pid import FuzzyGainScheduler
from hedgedyn.control.protocol import reference_vector


def test_controllers_share_base_gains(arm, tuned) -> None:
    pid = hd.paper.controller("PID", arm, tuned=tuned)
    fpid = hd.paper.controller("FPID", arm, tuned=tuned)
    anfis = hd.paper.controller("ANFIS-PID", arm, tuned=tuned)
    for ctrl, name in ((pid, "PID"), (fpid, "FPID"), (anfis, "ANFIS-PID")):
        assert isinstance(ctrl, PID) and ctrl.name == name
        np.testing.assert_array_equal(ctrl.gains.as_array(), tuned.gains.as_array())
        np.testing.assert_array_equal(ctrl.u_max, arm.rated_voltage)
        assert ctrl.dt == hd.paper.DT == 1e-3
        assert ctrl.derivative_filter is None and ctrl.anti_windup == "clamping"
    assert pid.schedule is None and fpid.schedule is not None and anfis.schedule is not None
    assert fpid.schedule_casadi is not None and anfis.schedule_casadi is not None


def test_fpid_gains_are_base_plus_fuzzy_increments(arm, tuned) -> None:
    fpid = hd.paper.controller("FPID", arm, tuned=tuned)
    e = np.array([1e-5, -3e-4, 2e-3, 1e-4])
    r = reference_vector(e, np.zeros(4))
    fpid.step(0.0, r, np.zeros(12))  # first sample: ec = 0
    sched = FuzzyGainScheduler.from_error_bounds(tuned.e_max, tuned.ec_max)
    dk = sched.fis.evaluate(sched.quantise(e, np.zeros(4)))
    np.testing.assert_allclose(fpid.logged()["gains"], tuned.gains.as_array() + dk.T, rtol=1e-12)


def test_fpid_schedule_casadi_equals_its_python_schedule(arm, tuned) -> None:
    fpid = hd.paper.controller("FPID", arm, tuned=tuned, schedule_form="exact")
    rng = np.random.default_rng(3)
    for _ in range(5):
        e, ec = rng.normal(0, 1, 4) * tuned.e_max, rng.normal(0, 1, 4) * tuned.ec_max
        np.testing.assert_allclose(
            np.asarray(fpid.schedule_casadi(e, ec)), fpid.schedule(e, ec), rtol=1e-12, atol=1e-15
        )


@pytest.mark.parametrize("name", ["FPID", "ANFIS-PID"])
def test_lookup_schedules_are_within_their_measured_error(arm, tuned, name) -> None:
    # The default CasADi form (97 x 97 tables) against exact evaluation in NumPy at random
    # errors, as a fraction of each increment's spread over the samples. The FPID's linear
    # table is within 0.30 / 0.30 / 0.68 % of each increment's universe (Fis.to_lookup's
    # measured error): 1 % of the spread bounds it. The ANFIS-PID's B-splines of smooth
    # networks are within 1e-5 (measured 8.6e-6): 1e-4, so a coarser or linear table fails.
    ctrl = hd.paper.controller(name, arm, tuned=tuned)
    rng = np.random.default_rng(4)
    exact, table = [], []
    for _ in range(300):
        e, ec = rng.normal(0, 0.5, 4) * tuned.e_max, rng.normal(0, 0.5, 4) * tuned.ec_max
        exact.append(ctrl.schedule(e, ec))
        table.append(np.asarray(ctrl.schedule_casadi(e, ec)))
    exact_a, table_a = np.array(exact), np.array(table)
    spread = exact_a.max(axis=0) - exact_a.min(axis=0)
    assert np.all(spread > 0)
    worst = np.max(np.abs(table_a - exact_a).max(axis=0) / spread)
    assert worst < (0.01 if name == "FPID" else 1e-4), worst
    assert np.max(np.abs(table_a - exact_a)) > 0  # a table, not the exact form


def test_tuned_defaults_to_the_cases_base_gains(arm, tuned_side) -> None:
    pid = hd.paper.controller("PID", arm, case="side")
    np.testing.assert_allclose(pid.gains.as_array(), tuned_side.gains.as_array(), rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "LQR"}, "controller must be one of"),
        ({"name": "ANFIS-PID", "anfis_source": "oracle"}, "source must be one of"),
        ({"name": "FPID", "case": "bottom"}, "case"),
    ],
)
def test_bad_names_raise(arm, tuned, kwargs, match) -> None:
    name = kwargs.pop("name")
    with raises(ValueError, match=match):
        hd.paper.controller(
            name, arm, **({"tuned": tuned} if "case" not in kwargs else {}), **kwargs
        )
