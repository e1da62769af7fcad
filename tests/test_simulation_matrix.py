"""The whole matrix: engines x cylinder models x valve models x controller forms (STYLE.md 14).

Every cell of ``engine`` ("continuous", "sampled", "rk4") x plant model (load-pressure with the
linear or the orifice valve, two-chamber with the orifice valve) x controller form (PID, FPID,
ANFIS-PID of :func:`hedgedyn.paper.controller`; FF+PID,
:class:`hedgedyn.control.feedforward.FeedforwardPID`; the PD + gravity-compensation law of the
tutorial ``docs/tutorials/custom_controller.rst``) runs 0.05 s and either succeeds, tracking
within a bound, or is refused with a clear :class:`hedgedyn.HedgedynError`. Each cell has its
own timeout, so a hang fails its cell instead of stalling CI.

Refused by the library, and tested as such: the two-chamber model with the linear valve (it
needs the orifice valve's four metering edges), FF+PID on the two-chamber model (its flatness
inversion is the load-pressure model's). Not a cell: the tutorial's law on the two-chamber
model, whose holding voltage the tutorial derives from the load-pressure torque equation (user
code, written for that model).

The cells run without generated C (``jit=False``; the sampled engine's IDAS with
``IdasOptions(jit=False)``): a fresh CI machine would otherwise compile one library per cell.
The compiled paths are tested by each engine's own module; the 10 s matrix is
``benchmarks/matrix.py``. Also here: the hypothesis property that plants drawn from the
declared parameter ranges (:attr:`hedgedyn.params.HydraulicParams.ranges`) terminate on every
engine within a budget, with success or a clear failure.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pytest
from conftest import raises
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hedgedyn as hd
from hedgedyn.control import PID, LawController, static_laws
from hedgedyn.control.feedforward import FeedforwardPID
from hedgedyn.errors import BudgetError, HedgedynError, InputError
from hedgedyn.params import load_params
from hedgedyn.plant import IdasOptions

ENGINES = ("continuous", "sampled", "rk4")
PLANTS = (("load-pressure", "linear"), ("load-pressure", "orifice"), ("two-chamber", "orifice"))
CONTROLLERS = ("PID", "FPID", "ANFIS-PID", "FF+PID", "PD+G")
T_FINAL = 0.05
REF = hd.paper.reference("top")
#: Tracking bound of a 0.05 s cell (rad): the top case starts on its reference and moves by
#: less than 1e-3 rad in 0.05 s; every controller here stays within 1e-4 rad of it (the
#: largest MAE over the cells, measured, is 3.1e-5 rad, joint 3, two-chamber PID).
MAE_BOUND = 1e-4


def _no_jit(engine: str) -> dict:
    return {"options": IdasOptions(jit=False)} if engine == "sampled" else {"jit": False}


@functools.cache
def _arm(cylinder: str, valve: str) -> hd.HydraulicArm:
    return hd.HydraulicArm.default(cylinder_model=cylinder, valve_model=valve)


def pd_gravity(arm: hd.HydraulicArm, kp, kd, dt: float = 1e-3) -> LawController:
    """The tutorial's PD law with gravity compensation (``custom_controller.rst``), verbatim
    but for the arm as an argument."""
    n = arm.n_joints
    t = ca.SX.sym("t")
    r, y, p = ca.SX.sym("r", 3 * n), ca.SX.sym("y", 3 * n), ca.SX.sym("p", 2 * n)
    q_ref, qd_ref = r[:n], r[n : 2 * n]
    q, qd = y[:n], y[n : 2 * n]
    kp_s, kd_s = p[:n], p[n:]
    u0 = ca.SX.sym("u0", n)
    g = arm.rigid_body.symbolic.gravity(q_ref)
    tau_dot = arm.actuators.function(q_ref, ca.DM.zeros(n), g, u0)[0]
    a = ca.substitute(tau_dot, u0, ca.DM.zeros(n))
    b = ca.substitute(ca.diag(ca.jacobian(tau_dot, u0)), u0, ca.DM.zeros(n))
    u_hold = -a / b
    v = u_hold + kp_s * (q_ref - q) + kd_s * (qd_ref - qd)
    u_max = arm.rated_voltage
    u = ca.fmin(ca.fmax(v, -u_max), u_max)
    law = ca.Function("pd_gravity", [t, r, y, p], [u, u_hold], ["t", "r", "y", "p"], ["u", "log"])
    discrete, continuous = static_laws(
        law, p=np.concatenate([kp, kd]), log_shapes={"u_hold": (n,)}
    )
    return LawController(discrete, dt=dt, name="PD+G", continuous=continuous)


@functools.cache
def _controller(cylinder: str, valve: str, name: str):
    arm = _arm(cylinder, valve)
    # the gains tuned on the default arm for every model: the matrix is of engines, models
    # and controller forms, not of the tuner (whose Nelder-Mead optimum on a model variant
    # moves with the last bits of the plant's arithmetic)
    tuned = hd.paper.base_gains("top", _arm("load-pressure", "linear"))
    if name == "FF+PID":
        pid = PID(gains=tuned.gains, dt=1e-3, u_max=arm.rated_voltage, name="PID")
        return FeedforwardPID(arm, REF, pid, name="FF+PID")
    if name == "PD+G":
        return pd_gravity(arm, tuned.gains.kp, tuned.gains.kd)
    return hd.paper.controller(name, arm, tuned=tuned)


def _cells():
    for engine in ENGINES:
        for cylinder, valve in PLANTS:
            for name in CONTROLLERS:
                if cylinder == "two-chamber" and name in ("FF+PID", "PD+G"):
                    continue  # refused (FF+PID) or not applicable (PD+G): tests below
                yield pytest.param(
                    engine, cylinder, valve, name, id=f"{engine}-{cylinder}-{valve}-{name}"
                )


@pytest.mark.timeout(120)
@pytest.mark.filterwarnings("ignore::hedgedyn.errors.HedgedynWarning")  # ANFIS nets: nominal plant
@pytest.mark.parametrize(("engine", "cylinder", "valve", "name"), list(_cells()))
def test_cell_runs_and_tracks(engine, cylinder, valve, name) -> None:
    arm = _arm(cylinder, valve)
    ctrl = _controller(cylinder, valve, name)
    x0 = hd.paper.initial_state("top", arm)
    res = hd.simulate(
        arm,
        ctrl,
        REF,
        t_final=T_FINAL,
        x0=x0,
        engine=engine,
        max_wall_time=60.0,
        **_no_jit(engine),
    )
    assert res.success, res.message
    assert res.t.size == round(T_FINAL / 1e-3) + 1 and res.stats["engine"] == engine
    mae = res.metrics().mae
    assert np.all(np.isfinite(mae)) and np.all(mae < MAE_BOUND), mae
    assert np.all(np.abs(res.u) <= arm.rated_voltage + 1e-12)


@pytest.mark.timeout(60)
def test_two_chamber_with_linear_valve_is_refused() -> None:
    with raises(InputError, match="two-chamber.*needs valve_model='orifice'"):
        hd.HydraulicArm.default(cylinder_model="two-chamber", valve_model="linear")


@pytest.mark.timeout(60)
def test_feedforward_refuses_the_two_chamber_model() -> None:
    arm = _arm("two-chamber", "orifice")
    tuned = hd.paper.base_gains("top", arm)
    pid = PID(gains=tuned.gains, dt=1e-3, u_max=arm.rated_voltage, name="PID")
    with raises(InputError, match="load-pressure model.*16"):
        FeedforwardPID(arm, REF, pid)


# ------------------------------------------------------------------ property: plants terminate
_BASE = load_params()
_KEYS = tuple(sorted(_BASE.ranges))


def _plant_values(fractions: list[float]) -> dict[str, float]:
    """Parameter values at ``fractions`` of their declared ranges; a Coulomb friction at the
    fraction of its joint's static friction (the ranges overlap, and Coulomb <= static is a
    law of the friction model that independent draws would break)."""
    f = dict(zip(_KEYS, fractions, strict=True))
    for key in _KEYS:
        if key.endswith("friction.coulomb"):
            f[key] = f[key.replace("coulomb", "static")]
    return {k: lo + f[k] * (hi - lo) for k, (lo, hi) in _BASE.ranges.items()}


@functools.cache
def _nominal_pid():
    return hd.paper.controller("PID", _arm("load-pressure", "linear"))


@pytest.mark.timeout(240)
@settings(
    max_examples=6,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    fractions=st.lists(
        st.floats(0.0, 1.0, allow_nan=False), min_size=len(_KEYS), max_size=len(_KEYS)
    ),
    cylinder=st.sampled_from(["load-pressure", "two-chamber"]),
)
def test_plants_from_the_declared_ranges_terminate_on_every_engine(fractions, cylinder) -> None:
    params = _BASE.with_values(_plant_values(fractions))
    arm = hd.HydraulicArm.default(params=params, cylinder_model=cylinder, valve_model="orifice")
    x0 = hd.paper.initial_state("top", arm)
    for engine in ENGINES:
        try:
            res = hd.simulate(
                arm,
                _nominal_pid(),
                REF,
                t_final=T_FINAL,
                x0=x0,
                engine=engine,
                max_wall_time=30.0,
                **_no_jit(engine),
            )
        except HedgedynError as exc:  # a clear failure: the time reached and why
            assert "t = " in str(exc) or isinstance(exc, InputError), exc
            assert not isinstance(exc, BudgetError) or "budget" in str(exc)
        else:
            assert res.success and res.t[-1] == pytest.approx(T_FINAL)
