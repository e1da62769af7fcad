r"""The performance suite (issues 6, 11): hedgedyn's engines against their peers, side by side.

``python benchmarks/perf.py`` runs it; it measures in one run and writes a JSON and a markdown
table:

``closed_loop``
    Each Table 1 controller's 10 s closed loop on the coupled plant (1 ms sampling) on every
    engine of :func:`hedgedyn.simulate`: ``"sampled"`` (Python loop + IDAS), ``"rk4"`` (the
    compiled loop with IDAS, and with RK4 in JIT-compiled C and in CasADi's virtual machine)
    and ``"continuous"`` (the default: the law in the DAE, one IDAS call); the PID loop with
    Pinocchio in the DAE (:class:`hedgedyn.pinocchio_loop.PinocchioHydraulicArm`) and a plain
    SciPy baseline (a Python loop over samples calling ``solve_ivp`` with a Pinocchio + NumPy
    right-hand side, as a user would write it without this toolkit).
``rigid``
    The rigid arm alone under PD control (10 s): our compiled RK4, a Python RK4 over
    Pinocchio's ``aba``, and roboticstoolbox-python's ``fdyn`` (optional; run in the
    interpreter of ``--rtb-python`` when it cannot share this environment).
``fuzzy``
    The 49-rule fuzzy-PID system: one evaluation and a batch of 10,000, against
    scikit-fuzzy's ``ControlSystemSimulation``; and the 4-joint gain scheduler called once per
    control sample (``benchmarks/fuzzy_bench.py`` runs this section alone).
``anfis``
    Hybrid-learning epoch (49 rules, 10k samples), Jang's sinc example, and xanfis on the same
    data (optional, ``--xanfis-python``; ``benchmarks/anfis_bench.py`` runs these alone).
``floor``
    The arithmetic floor of the compiled loop: model evaluations times the time of one.
``table1``
    ``hedgedyn table1`` end to end in a fresh process (default engine), and the same table
    with the ``"rk4"`` engine, with the metrics of both checked against the closed-loop runs.
``sweep``
    In-process sweep throughput of 10 s runs (:func:`hedgedyn.studies.sweep.run_one`) over the
    nominal-plant perturbation families, every controller.

Every timed result is checked before its time is reported (the check is in the table); a
failed check raises :class:`BenchmarkError` and no time is reported for it. Times are the
median of ``--repeats`` runs after one warm-up (build and JIT excluded), with the minimum and
maximum; peak memory is the rise of the process's resident set during the timed runs
(``VmHWM``, reset through ``/proc/self/clear_refs``).

This is a script module of ``benchmarks/`` (not part of the hedgedyn package): import it with
``benchmarks/`` on ``sys.path``.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

import hedgedyn as hd
from hedgedyn._jit import compile_function
from hedgedyn.anfis import Anfis, least_squares_consequents
from hedgedyn.anfis.jang import example1_data
from hedgedyn.control.fuzzy_pid import LABELS, FuzzyGainScheduler, fuzzy_pid_fis
from hedgedyn.pinocchio_loop import PinocchioHydraulicArm
from hedgedyn.studies import sweep

__all__ = [
    "SECTIONS",
    "BenchmarkError",
    "Row",
    "add_bench_arguments",
    "bench_anfis",
    "bench_command",
    "bench_epoch_10k",
    "bench_fuzzy",
    "bench_sinc",
    "bench_xanfis",
    "compile_c",
    "markdown",
    "measure",
    "require",
    "rigid_compiled",
    "rigid_problem",
    "rigid_python_rk4",
    "run_suite",
    "scipy_loop",
    "targets",
]

DT = hd.paper.DT  # s, the paper's sampling period (section 5)
T_FINAL = hd.paper.T_FINAL  # s, the paper's simulated time (section 5)
CASE = "top"  # the Table 1 case


class BenchmarkError(RuntimeError):
    """A benchmarked result failed its correctness check (no time is reported for it)."""


@dataclass
class Row:
    """One measured line of the table."""

    section: str
    case: str
    engine: str
    times: list[float]
    simulated_s: float | None = None
    scaled_to_s: float | None = None
    counters: dict[str, Any] = field(default_factory=dict)
    peak_mb: float | None = None
    check: str = ""

    @property
    def wall(self) -> float:
        """Median wall time of the timed runs (s), scaled to ``scaled_to_s`` if set."""
        return statistics.median(self.times) * self._scale

    @property
    def _scale(self) -> float:
        if self.scaled_to_s and self.simulated_s:
            return self.scaled_to_s / self.simulated_s
        return 1.0

    def as_dict(self) -> dict[str, Any]:
        out = {
            "section": self.section,
            "case": self.case,
            "engine": self.engine,
            "wall_s_median": self.wall,
            "wall_s_min": min(self.times) * self._scale,
            "wall_s_max": max(self.times) * self._scale,
            "runs": len(self.times),
            "times_s": self.times,
            "simulated_s": self.simulated_s,
            "scaled_to_s": self.scaled_to_s,
            "peak_mb": self.peak_mb,
            "check": self.check,
            **self.counters,
        }
        sim = self.scaled_to_s or self.simulated_s
        if sim:
            out["sim_s_per_wall_s"] = sim / self.wall
        return out


# ------------------------------------------------------------------------------ measuring
def _rss_kb(key: str) -> int | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def measure(
    fn: Callable[[], Any], repeats: int, *, warmup: bool = True
) -> tuple[Any, list[float], float | None]:
    """``(last result, wall times, peak MB)`` of ``repeats`` calls of ``fn`` after a warm-up.

    The peak is the rise of the resident set above its value before the timed calls (Linux
    ``VmHWM``); ``None`` where ``/proc/self/clear_refs`` is not available.
    """
    if warmup:
        fn()
    ok = _reset_peak()
    before = _rss_kb("VmRSS")
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    peak = _rss_kb("VmHWM")
    mb = (peak - before) / 1024.0 if ok and peak is not None and before is not None else None
    return out, times, mb


def require(ok: bool, what: str) -> None:
    """Raise :class:`BenchmarkError` with ``what`` unless ``ok`` (a failed check)."""
    if not ok:
        raise BenchmarkError(what)


def compile_c(fn: ca.Function) -> ca.Function:
    """``fn`` compiled to C exactly as hedgedyn's ``"rk4"`` engine compiles its loop.

    The benchmarks are the project's own tooling, not a user of the library: they call the
    package's private JIT utility (``hedgedyn._jit.compile_function``: the same flags, cached
    on disk) instead of restating its flags, so the timed code cannot drift from the engine's.
    """
    return compile_function(fn)


# ------------------------------------------------------------------------------ closed loop
def _max_dq(a, b) -> float:
    k = min(len(a.q), len(b.q))
    return float(np.max(np.abs(a.q[:k] - b.q[:k])))


def scipy_loop(arm, ctrl, ref, x0, t_final: float, dt: float):
    """The SciPy baseline: Python loop over samples, ``solve_ivp`` (LSODA) per sample.

    Right-hand side: Pinocchio's ``crba`` and ``nonLinearEffects`` for the rigid body, the
    hydraulic torque dynamics (Eq. 9-16) as one numerical call of the actuators' CasADi
    expressions, ``numpy.linalg.solve`` for the accelerations: the equations of
    :attr:`HydraulicArm.rates_function`, written the way a SciPy user would. The controller
    is sampled through its :meth:`step` (reference ``(q, qd, qdd)``, outputs ``(q, qd, tau)``).
    """
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    n = arm.n_joints
    model = arm.rigid_body.pinocchio_model
    data = model.createData()
    q_s, w_s, tau_s, u_s = (ca.SX.sym(k, n) for k in ("q", "w", "tau", "u"))
    hyd = ca.Function(
        "hyd", [q_s, w_s, tau_s, u_s], list(arm.actuators.function(q_s, w_s, tau_s, u_s))
    )
    nfev = [0]

    def rhs(_t, x, u):
        nfev[0] += 1
        q, w, tau = x[:n], x[n : 2 * n], x[2 * n :]
        tau_dot, refl, loss = (np.asarray(v).ravel() for v in hyd(q, w, tau, u))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        b = pin.nonLinearEffects(model, data, q, w)
        a = np.linalg.solve(M + np.diag(refl), tau - b - loss)
        return np.concatenate([w, a, tau_dot])

    ctrl.reset()
    K = round(t_final / dt)
    t = np.arange(K + 1) * dt
    r = np.hstack(ref(t))  # (K + 1, 3n): q_ref, qd_ref, qdd_ref
    xs = np.empty((K + 1, 3 * n))
    x = np.array(x0, dtype=float)
    atol = np.repeat([1e-8, 1e-7, 1e-4], n)
    nsteps = 0
    for k in range(K + 1):
        xs[k] = x
        u = ctrl.step(float(t[k]), r[k], arm.outputs(x))
        if k == K:
            break
        sol = solve_ivp(rhs, (t[k], t[k + 1]), x, method="LSODA", rtol=1e-6, atol=atol, args=(u,))
        if not sol.success:
            raise BenchmarkError(f"solve_ivp failed at t = {t[k]}: {sol.message}")
        nsteps += sol.t.size - 1
        x = sol.y[:, -1]
    return t, xs, nsteps, nfev[0]


def _max_rel_metrics(a, b) -> float:
    """Largest relative difference of the per-joint MAE and RMSE of run ``a`` from run ``b``."""
    ma, mb = a.metrics(), b.metrics()
    return float(
        max(np.max(np.abs(ma.mae / mb.mae - 1.0)), np.max(np.abs(ma.rmse / mb.rmse - 1.0)))
    )


def bench_closed_loop(args, rows: list[Row], extra: dict[str, Any]) -> None:
    t0 = time.perf_counter()
    arm = hd.HydraulicArm.default()
    tuned = hd.paper.base_gains(CASE, arm)
    extra["setup_s"] = time.perf_counter() - t0
    ref, x0 = hd.paper.reference(CASE), hd.paper.initial_state(CASE, arm)
    T = args.t_final
    extra["runs"] = {}
    for name in hd.paper.CONTROLLERS:
        ctrl = hd.paper.controller(name, arm, case=CASE, tuned=tuned)
        py, times, mb = measure(
            lambda c=ctrl: hd.simulate(arm, c, ref, t_final=T, x0=x0, engine="sampled"),
            args.slow_repeats,
        )
        require(py.success and np.all(np.isfinite(py.q)), f"{name}: Python+IDAS run failed")
        st = py.stats
        rows.append(
            Row(
                "closed loop",
                name,
                "Python loop + IDAS",
                times,
                T,
                counters={
                    "idas_steps": int(st["nsteps"]),
                    "rhs_evals": int(st["n_call_daeF"]),
                    "jac_evals": int(st["n_call_jacF"]),
                },
                peak_mb=mb,
                check="reference",
            )
        )
        # the same computation as the Python loop (whose schedule is exact NumPy inference):
        # the exact CasADi schedule, not the default lookup table
        exact = hd.paper.controller(name, arm, case=CASE, tuned=tuned, schedule_form="exact")
        ci, times, mb = measure(
            lambda c=exact: hd.simulate(
                arm, c, ref, t_final=T, x0=x0, engine="rk4", integrator="idas"
            ),
            args.repeats,
        )
        d = _max_dq(ci, py)
        # 1e-8 rad: the same integrator and law; the NumPy and CasADi forms of the fuzzy
        # inference differ by rounding (~1e-15), which IDAS's adaptive steps carry to ~2e-9 rad
        # over 10 s on the lightly damped plant
        require(d < 1e-8, f"{name}: compiled IDAS differs from the Python loop by {d:.2e} rad")
        rows.append(
            Row(
                "closed loop",
                name,
                "compiled + IDAS (exact schedule)",
                times,
                T,
                counters={"idas_steps": int(st["nsteps"]), "rhs_evals": int(st["n_call_daeF"])},
                peak_mb=mb,
                check=f"max|dq| vs Python+IDAS {d:.1e} rad (same integrator: same counts)",
            )
        )
        for jit in (True, False):
            cr, times, mb = measure(
                lambda c=ctrl, j=jit: hd.simulate(
                    arm, c, ref, t_final=T, x0=x0, engine="rk4", integrator="rk4", jit=j
                ),
                args.repeats,
            )
            d = _max_dq(cr, py)
            dm = float(np.max(np.abs(cr.metrics().mae / py.metrics().mae - 1.0)))
            # 1e-3 rad: over 10 s on the lightly damped plant of issue 12 the reference itself
            # (IDAS at rtol 1e-6, restarted every sample) drifts by ~2e-4 rad; RK4 is the
            # closer of the two to the loop at rtol 1e-10 (benchmarks/engines.py: MAE off by
            # 2e-8 against 6e-5). The metrics are what the comparison needs.
            require(
                d < 1e-3 and dm < 1e-2,
                f"{name}: RK4 differs from IDAS by {d:.2e} rad / MAE {dm:.2e}",
            )
            rows.append(
                Row(
                    "closed loop",
                    name,
                    "compiled + RK4 (C, JIT)" if jit else "compiled + RK4 (CasADi VM)",
                    times,
                    T,
                    counters={"rhs_evals": int(cr.stats["rhs_evals"])},
                    peak_mb=mb,
                    check=f"max|dq| vs IDAS {d:.1e} rad, MAE within {dm:.1e}",
                )
            )
        ct, times, mb = measure(
            lambda c=ctrl: hd.simulate(arm, c, ref, t_final=T, x0=x0, engine="continuous"),
            args.repeats,
        )
        d = _max_rel_metrics(ct, py)
        require(
            ct.success and d <= 0.01,
            f"{name}: the continuous engine's MAE/RMSE differ from the sampled loop's by "
            f"{d:.2e} (relative), more than the 1 % of issue 11",
        )
        extra.setdefault("continuous_vs_sampled_max_rel", {})[name] = d
        rows.append(
            Row(
                "closed loop",
                name,
                "continuous (one IDAS call, default engine)",
                times,
                T,
                counters={"idas_steps": int(ct.stats["nsteps"])},
                peak_mb=mb,
                check=f"MAE/RMSE within {d:.1e} (relative) of Python+IDAS (another loop: no "
                "1 ms hold, exact error rate)",
            )
        )
        extra["runs"][name] = {"python_idas": py, "rk4": cr, "continuous": ct}

    # Pinocchio in the loop and the SciPy baseline (PID; the plant's cost does not depend on
    # the controller), over a window scaled to 10 s.
    pid = hd.paper.controller("PID", arm, case=CASE, tuned=tuned)
    ref_run = extra["runs"]["PID"]["python_idas"]
    W = args.pinocchio_window
    parm = PinocchioHydraulicArm.from_arm(arm)
    pr, times, mb = measure(
        lambda: hd.simulate(parm, pid, ref, t_final=W, x0=x0, engine="sampled"), args.slow_repeats
    )
    d = _max_dq(pr, ref_run)
    require(d < 1e-6, f"Pinocchio in the loop differs from the SX plant by {d:.2e} rad")
    rows.append(
        Row(
            "closed loop",
            "PID",
            "Pinocchio in the DAE, Python loop + IDAS",
            times,
            W,
            T,
            counters={
                "idas_steps": int(pr.stats["nsteps"]),
                "rhs_evals": int(pr.stats["n_call_daeF"]),
            },
            peak_mb=mb,
            check=f"max|dq| vs SX plant {d:.1e} rad",
        )
    )
    pc, times, mb = measure(
        lambda: hd.simulate(parm, pid, ref, t_final=W, x0=x0, engine="rk4", integrator="idas"),
        args.slow_repeats,
    )
    d = _max_dq(pc, ref_run)
    require(d < 1e-6, f"compiled Pinocchio loop differs from the SX plant by {d:.2e} rad")
    rows.append(
        Row(
            "closed loop",
            "PID",
            "Pinocchio in the DAE, compiled + IDAS",
            times,
            W,
            T,
            counters={"idas_steps": int(pr.stats["nsteps"])},
            peak_mb=mb,
            check=f"max|dq| vs SX plant {d:.1e} rad",
        )
    )
    W = args.scipy_window
    sp, times, mb = measure(
        lambda: scipy_loop(arm, pid, ref, x0, W, DT), args.slow_repeats, warmup=False
    )
    _, xs, nsteps, nfev = sp
    k = xs.shape[0]
    d = float(np.max(np.abs(xs[:, : arm.n_joints] - ref_run.q[:k])))
    require(d < 1e-5, f"SciPy baseline differs from IDAS by {d:.2e} rad")
    rows.append(
        Row(
            "closed loop",
            "PID",
            "SciPy solve_ivp per sample (Pinocchio + NumPy RHS)",
            times,
            W,
            T,
            counters={"idas_steps": None, "solver_steps": nsteps, "rhs_evals": nfev},
            peak_mb=mb,
            check=f"max|dq| vs IDAS {d:.1e} rad",
        )
    )


# ------------------------------------------------------------------------------ rigid arm, PD
#: PD task of the rigid-only comparison: natural frequency (rad/s) and damping ratio of each
#: joint's PD loop about the start pose, gains Kp = w^2 M_jj, Kd = 2 zeta w M_jj (assumed:
#: a stiff, well-damped loop that tracks Eq. 6 with a few mrad of gravity sag).
PD_OMEGA, PD_ZETA = 20.0, 0.7

_RTB_WORKER = r"""
import json, sys, time
import numpy as np
import roboticstoolbox as rtb
cfg = json.loads(sys.argv[1])
robot = rtb.Robot.URDF(cfg["urdf"])
q0, qf, tf = (np.array(cfg[k]) for k in ("q0", "qf", "tf"))
Kp, Kd = np.array(cfg["kp"]), np.array(cfg["kd"])
def qref(t):
    s = min(max(t, 0.0), float(tf)) / float(tf)
    h = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
    return q0 * (1.0 - h) + qf * h
def torque(rb, t, q, qd):
    return Kp * (qref(t) - q) - Kd * qd
grav = robot.gravload(q0)
times = []
for _ in range(cfg["repeats"]):
    t0 = time.perf_counter()
    tg = robot.fdyn(cfg["window"], q0, torque, qd0=np.zeros(4), solver="RK45",
                    solver_args={"max_step": cfg["dt"]}, dt=cfg["dt"])
    times.append(time.perf_counter() - t0)
print(json.dumps({"version": rtb.__version__, "times": times, "t": np.asarray(tg.t).tolist(),
                  "q": np.asarray(tg.q).tolist(), "gravload": np.asarray(grav).tolist()}))
"""


def rigid_problem(arm):
    """``(reference, kp, kd)`` of the rigid-only PD task (:data:`PD_OMEGA`, :data:`PD_ZETA`)."""
    ref = hd.paper.reference(CASE)
    M0 = arm.rigid_body.mass_matrix(ref.q0)
    kp = PD_OMEGA**2 * np.diag(M0)
    kd = 2.0 * PD_ZETA * PD_OMEGA * np.diag(M0)
    return ref, kp, kd


def rigid_compiled(arm, ref, kp, kd, t_final: float, dt: float):
    """Our rigid-only run: RK4 at ``dt`` over the CasADi twin, PD evaluated at each stage."""
    n = arm.n_joints
    sym = arm.rigid_body.symbolic
    x, t = ca.SX.sym("x", 2 * n), ca.SX.sym("t")
    q, v = x[:n], x[n:]
    s = ca.fmin(ca.fmax(t, 0.0), ref.tf) / ref.tf
    h = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
    qr = ca.DM(ref.q0) * (1.0 - h) + ca.DM(ref.qf) * h
    tau = ca.DM(kp) * (qr - q) - ca.DM(kd) * v
    acc = ca.solve(sym.mass_matrix(q), tau - sym.bias(q, v))
    f = ca.Function("rigid_rates", [x, t], [ca.cse(ca.vertcat(v, acc))], {"never_inline": True})
    xs, ts = ca.SX.sym("x", 2 * n), ca.SX.sym("t")
    k1 = f(xs, ts)
    k2 = f(xs + 0.5 * dt * k1, ts + 0.5 * dt)
    k3 = f(xs + 0.5 * dt * k2, ts + 0.5 * dt)
    k4 = f(xs + dt * k3, ts + dt)
    step = ca.Function(
        "rigid_step", [xs, ts], [xs + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4), ts + dt]
    )
    K = round(t_final / dt)
    loop = compile_c(step).mapaccum("rigid_loop", K, [0, 1], [0, 1])
    x0 = np.concatenate([ref.q0, np.zeros(n)])

    def run():
        xa, _ = loop(x0, 0.0)
        return np.vstack([x0, np.asarray(xa).T])

    return run


def rigid_python_rk4(arm, ref, kp, kd, t_final: float, dt: float):
    """``(run, f)``: the same RK4 in Python over Pinocchio's ``aba``, and its right-hand side."""
    import pinocchio as pin

    model = arm.rigid_body.pinocchio_model
    data = model.createData()
    n = arm.n_joints

    def f(t, x):
        q, v = x[:n], x[n:]
        s = min(max(t, 0.0), ref.tf) / ref.tf
        h = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        tau = kp * (ref.q0 * (1.0 - h) + ref.qf * h - q) - kd * v
        return np.concatenate([v, pin.aba(model, data, q, v, tau)])

    def run():
        K = round(t_final / dt)
        xs = np.empty((K + 1, 2 * n))
        x = np.concatenate([ref.q0, np.zeros(n)])
        xs[0] = x
        for k in range(K):
            t = k * dt
            k1 = f(t, x)
            k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1)
            k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2)
            k4 = f(t + dt, x + dt * k3)
            x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            xs[k + 1] = x
        return xs

    return run, f


def rtb_python(args) -> str | None:
    """The interpreter with roboticstoolbox-python: this one, ``--rtb-python``, or None."""
    if importlib.util.find_spec("roboticstoolbox") is not None:
        return sys.executable
    return args.rtb_python or None


def bench_rigid(args, rows: list[Row], extra: dict[str, Any]) -> None:
    from scipy.integrate import solve_ivp

    arm = hd.HydraulicArm.default()
    ref, kp, kd = rigid_problem(arm)
    T = args.t_final
    run = rigid_compiled(arm, ref, kp, kd, T, DT)
    ours, times, mb = measure(run, args.repeats)
    py_run, f = rigid_python_rk4(arm, ref, kp, kd, T, DT)
    W = args.rtb_window
    kw = round(W / DT)
    t_w = np.arange(kw + 1) * DT
    oracle = solve_ivp(f, (0.0, W), ours[0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t_w)
    d = float(np.max(np.abs(ours[: kw + 1, :4] - oracle.y[:4].T)))
    require(d < 1e-6, f"rigid RK4 differs from a tight DOP853 (Pinocchio aba) by {d:.2e} rad")
    rows.append(
        Row(
            "rigid PD",
            "rigid arm",
            "hedgedyn compiled RK4 (C, JIT)",
            times,
            T,
            counters={"rhs_evals": 4 * round(T / DT)},
            peak_mb=mb,
            check=f"max|dq| vs DOP853 rtol 1e-11 {d:.1e} rad",
        )
    )
    pyres, times, mb = measure(py_run, max(1, args.slow_repeats), warmup=False)
    d = float(np.max(np.abs(pyres[:, :4] - ours[:, :4])))
    require(d < 1e-9, f"Python RK4 over Pinocchio differs from ours by {d:.2e} rad")
    rows.append(
        Row(
            "rigid PD",
            "rigid arm",
            "Python RK4 over Pinocchio aba",
            times,
            T,
            counters={"rhs_evals": 4 * round(T / DT)},
            peak_mb=mb,
            check=f"max|dq| vs ours {d:.1e} rad (same method)",
        )
    )
    py = rtb_python(args)
    if py is None:
        extra["rtb"] = "skipped: roboticstoolbox-python not importable and no --rtb-python"
        return
    cfg = {
        "urdf": str(hd.urdf_path()),
        "q0": ref.q0.tolist(),
        "qf": ref.qf.tolist(),
        "tf": ref.tf,
        "kp": kp.tolist(),
        "kd": kd.tolist(),
        "dt": DT,
        "window": W,
        "repeats": max(1, args.slow_repeats),
    }
    proc = subprocess.run(
        [py, "-c", _RTB_WORKER, json.dumps(cfg)],
        capture_output=True,
        text=True,
        check=False,
        timeout=3600,
    )
    if proc.returncode != 0:
        extra["rtb"] = f"skipped: the rtb worker failed: {proc.stderr.strip()[-800:]}"
        return
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    g = np.asarray(res["gravload"])
    g_ours = arm.rigid_body.gravity(ref.q0)
    require(
        np.allclose(g, g_ours, rtol=1e-9, atol=1e-9),
        f"rtb's URDF model differs from ours: gravload {g} vs {g_ours}",
    )
    t_r, q_r = np.asarray(res["t"]), np.asarray(res["q"])
    q_o = np.column_stack([np.interp(t_r, t_w, oracle.y[j]) for j in range(4)])
    d = float(np.max(np.abs(q_r - q_o)))
    require(d < 1e-3, f"rtb fdyn differs from the DOP853 oracle by {d:.2e} rad")
    rows.append(
        Row(
            "rigid PD",
            "rigid arm",
            f"roboticstoolbox-python {res['version']} fdyn (RK45, max_step 1 ms)",
            res["times"],
            W,
            T,
            check=f"gravload equal; max|dq| vs DOP853 {d:.1e} rad (RK45 rtol 1e-3)",
        )
    )


# ------------------------------------------------------------------------------ fuzzy
def _skfuzzy_system(fis):
    """The same 49-rule system in scikit-fuzzy (universes sampled on 101 points)."""
    import skfuzzy
    from skfuzzy import control as ctrl

    def var(kind, v):
        u = np.linspace(v.range[0], v.range[1], 101)
        x = kind(u, v.name)
        for mf in v.mfs:
            sigma, c = mf.params
            x[mf.name] = skfuzzy.gaussmf(u, c, sigma)
        return x

    E, EC = (var(ctrl.Antecedent, v) for v in fis.inputs)
    outs = [var(ctrl.Consequent, v) for v in fis.outputs]
    for o in outs:
        o.defuzzify_method = "centroid"
    rules = []
    for rule in fis.rules:
        i, j = (int(a) - 1 for a in rule.antecedent)
        cons = [o[LABELS[int(k) - 1]] for o, k in zip(outs, rule.consequent, strict=True)]
        rules.append(ctrl.Rule(E[LABELS[i]] & EC[LABELS[j]], cons))
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules)), [o.label for o in outs]


def bench_fuzzy(args, rows: list[Row], extra: dict[str, Any]) -> None:
    fis = fuzzy_pid_fis()
    rng = np.random.default_rng(0)
    X = rng.uniform([-6.0, -3.0], [6.0, 3.0], size=(10_000, 2))  # the paper's universes
    Y = fis.evaluate(X)
    span = np.array([v.range[1] - v.range[0] for v in fis.outputs])
    n1 = 2000

    def per_eval(fn, n_per_call: int, calls: int):
        def many():
            for _ in range(calls):
                out = fn()
            return out

        out, times, mb = measure(many, args.repeats)
        return out, [t / (calls * n_per_call) for t in times], mb

    def add(engine, times, mb, check, n):
        r = Row("fuzzy", f"49-rule Mamdani, {n}", engine, times, peak_mb=mb, check=check)
        r.counters["us_per_eval"] = statistics.median(times) * 1e6
        rows.append(r)

    rows_iter = itertools.cycle(X)
    x_one = X[0]
    _, times, mb = per_eval(lambda: fis.evaluate(next(rows_iter)), 1, n1)
    add("hedgedyn NumPy (Fis.evaluate)", times, mb, "reference", "1 evaluation")
    jit = fis.to_casadi(jit=True)
    vm = fis.to_casadi()
    for label, f in (
        ("hedgedyn CasADi C (JIT)", jit),
        ("hedgedyn CasADi VM (MX vector form)", vm),
    ):
        d = float(np.max(np.abs(np.asarray(f(x_one)).ravel() - Y[0])))
        require(d < 1e-12, f"{label} differs from NumPy by {d:.2e}")
        xd = ca.DM(x_one)
        _, times, mb = per_eval(lambda f=f, xd=xd: f(xd), 1, n1)
        add(label + ", call from Python", times, mb, f"max diff vs NumPy {d:.1e}", "1 evaluation")
    _, times, mb = per_eval(lambda: fis.evaluate(X), len(X), 1)
    add("hedgedyn NumPy (Fis.evaluate)", times, mb, "reference", "batch of 10,000")
    XT = ca.DM(X.T)
    for label, f in (("hedgedyn CasADi C (JIT) map", jit), ("hedgedyn CasADi VM map", vm)):
        F = f.map(len(X))
        Yc = np.asarray(F(XT)).T
        d = float(np.max(np.abs(Yc - Y)))
        require(d < 1e-12, f"{label} differs from NumPy by {d:.2e}")
        _, times, mb = per_eval(lambda F=F: F(XT), len(X), 1)
        add(label, times, mb, f"max diff vs NumPy {d:.1e}", "batch of 10,000")
    _bench_scheduler(fis, per_eval, n1, rows)
    sim, names = _skfuzzy_system(fis)
    worst = 0.0
    n_sk = 200
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for x, y in zip(X[:n_sk], Y[:n_sk], strict=True):
            sim.input["E"], sim.input["EC"] = x
            sim.compute()
            ys = np.array([sim.output[k] for k in names])
            worst = max(worst, float(np.max(np.abs(ys - y) / span)))
        # scikit-fuzzy integrates the piecewise-linear interpolant (a continuous centroid);
        # hedgedyn and MATLAB sum 101 samples: equal to the grid's resolution, not to rounding.
        require(worst < 1e-2, f"scikit-fuzzy differs by {worst:.2e} of the output range")
        # scikit-fuzzy caches results per input value: a new input on every call.
        n_calls = 50
        sk_iter = iter(
            rng.uniform([-6.0, -3.0], [6.0, 3.0], size=(n_calls * (args.repeats + 1), 2))
        )

        def sk():
            sim.input["E"], sim.input["EC"] = next(sk_iter)
            sim.compute()

        _, times, mb = per_eval(sk, 1, n_calls)
    add(
        "scikit-fuzzy ControlSystemSimulation.compute()",
        times,
        mb,
        f"max diff vs hedgedyn {worst:.1e} of the output range (centroid discretisation)",
        "1 evaluation",
    )


def _bench_scheduler(fis, per_eval, calls: int, rows: list[Row]) -> None:
    """The 4-joint gain scheduler, called once per control sample (10,000 calls per 10 s run).

    Check: its increments equal the 49-rule system evaluated on the quantised, saturated
    errors ``(sat(ke e), sat(kec ec))`` computed here.
    """
    rng = np.random.default_rng(1)
    e, ec = rng.normal(0.0, 0.02, 4), rng.normal(0.0, 0.2, 4)  # rad, rad/s
    e_max, ec_max = 0.05, 0.5
    (elo, ehi), (clo, chi) = fis.inputs[0].range, fis.inputs[1].range
    Q = np.column_stack([np.clip(ehi / e_max * e, elo, ehi), np.clip(chi / ec_max * ec, clo, chi)])
    want = fis.evaluate(Q)
    base = FuzzyGainScheduler.from_error_bounds(e_max, ec_max, fis)
    for backend in ("numpy", "casadi"):
        sched = FuzzyGainScheduler(base.ke, base.kec, fis, backend=backend)
        d = float(np.max(np.abs(sched(e, ec) - want)))
        require(d < 1e-12, f"FuzzyGainScheduler ({backend}) differs from the FIS by {d:.2e}")
        _, times, mb = per_eval(lambda sched=sched: sched(e, ec), 1, calls)
        med = statistics.median(times)
        rows.append(
            Row(
                "fuzzy",
                "gain scheduler, 4 joints (1 call per control sample)",
                f"hedgedyn FuzzyGainScheduler, backend {backend!r}",
                times,
                peak_mb=mb,
                counters={"us_per_call": med * 1e6, "s_per_10s_run": med * 1e4},
                check=f"max diff vs Fis.evaluate of the quantised errors {d:.1e}",
            )
        )


# ------------------------------------------------------------------------------ ANFIS
_XANFIS_WORKER = r"""
import json, sys, time
import numpy as np
import xanfis
from xanfis import AnfisRegressor
d = np.load(sys.argv[1])
X, y = d["X"], d["y"]
out = {"version": xanfis.__version__, "runs": []}
for seed in [int(s) for s in sys.argv[2].split(",")]:
    model = AnfisRegressor(num_rules=16, mf_class="Gaussian", epochs=250, batch_size=len(X),
                           optim="Adam", early_stopping=False, valid_rate=None, seed=seed,
                           verbose=False)
    t0 = time.perf_counter()
    model.fit(X, y)
    dt = time.perf_counter() - t0
    pred = np.asarray(model.predict(X), dtype=float).ravel()
    out["runs"].append({"seed": seed, "seconds": dt, "pred": pred.tolist()})
print(json.dumps(out))
"""


def _smooth_10k(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform([-6.0, -3.0], [6.0, 3.0], size=(10_000, 2))  # the paper's E, EC universes
    return X, np.tanh(0.4 * X[:, 0]) * np.cos(0.8 * X[:, 1]) + 0.05 * X[:, 0] * X[:, 1]


def _timed_fits(make, X, y, repeat: int, epochs: int, step: float):
    """Train a fresh ``make()`` network ``repeat`` times: (wall times, last history, last net)."""
    times = []
    for _ in range(repeat):
        net = make()
        t0 = time.perf_counter()
        # the hybrid rule (Jang 1993) that the rows name; fit's default is variable projection
        h = net.fit(X, y, epochs=epochs, initial_step=step, method="hybrid")
        times.append(time.perf_counter() - t0)
    return times, h, net


def bench_epoch_10k(repeat: int) -> dict:
    """Hybrid epoch of the paper's structure (2 inputs x 7 ``gaussmf`` = 49 rules, 10k samples).

    Checks: the LSE consequents equal ``numpy.linalg.lstsq`` on the explicit design matrix
    (before timing); the training RMSE falls over the timed epochs. Target: <= 50 ms per epoch.
    """
    X, y = _smooth_10k()
    ranges = [[-6.0, 6.0], [-3.0, 3.0]]
    # Correctness: the LSE step against numpy.linalg.lstsq on the explicit design matrix.
    net = Anfis.grid(2, 7, ranges, mf="gaussmf")
    wbar = net.firing_strengths(X)
    Xa = np.column_stack([X, np.ones(len(X))])
    design = np.hstack([wbar[:, r : r + 1] * Xa for r in range(net.n_rules)])
    ref = np.linalg.lstsq(design, y, rcond=None)[0]
    err = np.abs(least_squares_consequents(net, X, y).ravel() - ref).max()
    if not err < 1e-8:
        raise BenchmarkError(f"LSE differs from numpy.linalg.lstsq by {err:.3g}")
    epochs = 10
    times, h, _ = _timed_fits(
        lambda: Anfis.grid(2, 7, ranges, mf="gaussmf"), X, y, repeat, epochs, 0.1
    )
    times = [t / epochs for t in times]
    if not (np.all(np.isfinite(h.train_rmse)) and h.train_rmse[-1] < h.train_rmse[0]):
        raise BenchmarkError(f"10k training did not lower the error: {h.train_rmse}")
    return {
        "case": "hybrid epoch, 2 inputs x 7 gaussmf = 49 rules, 10000 samples",
        "seconds_per_epoch_min": min(times),
        "seconds_per_epoch_median": float(np.median(times)),
        "target_seconds": 0.05,
        "lse_max_abs_diff_vs_numpy": float(err),
        "train_rmse_first_last": [float(h.train_rmse[0]), float(h.train_rmse[-1])],
    }


def bench_sinc(repeat: int) -> dict:
    """Jang's Example 1 (sinc): 121 points, 4 ``gbellmf`` per input, 250 hybrid epochs.

    Check: the kept network's RMSE, recomputed from ``predict``, equals the history's best and
    is <= 0.01. Target: <= 0.1 s.
    """
    X, z = example1_data()
    grid = [[-10, 10], [-10, 10]]
    times, h, net = _timed_fits(
        lambda: Anfis.grid(2, 4, grid, mf="gbellmf"), X, z, repeat, 250, 0.2
    )
    rmse = float(np.sqrt(np.mean((net.predict(X) - z) ** 2)))
    # equal to the history's best to rounding (absolutely too: the fit can reach ~1e-9)
    same = abs(rmse - h.best_train_rmse) <= 1e-10 * rmse + 1e-14
    if not (same and rmse <= 0.01):
        raise BenchmarkError(
            f"sinc: RMSE {rmse:.3g} (history's best {h.best_train_rmse:.3g}): not the kept "
            "network's, or > 0.01"
        )
    return {
        "case": "Jang Example 1 (sinc), 16 rules, 121 samples, 250 hybrid epochs",
        "seconds_min": min(times),
        "seconds_median": float(np.median(times)),
        "target_seconds": 0.1,
        "final_rmse": rmse,
        "target_rmse": 0.01,
        "epoch_rmse_first": float(h.train_rmse[0]),
    }


def bench_xanfis(python: str | None, seeds: list[int]) -> dict:
    """xanfis's ``AnfisRegressor`` on the sinc data, in the interpreter ``python``.

    16 Gaussian rules (its rules own their MFs), 250 full-batch epochs (LSE + Adam). xanfis
    pins ``numpy<=1.26``, so it runs in its own interpreter on data passed in an ``.npz``.
    Check: predictions finite, RMSE recomputed here. ``{"skipped": reason}`` without one.
    """
    if not python:
        return {"skipped": "no interpreter with xanfis (set --xanfis-python)"}
    X, z = example1_data()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "sinc.npz"
        np.savez(data, X=X, y=z)
        proc = subprocess.run(
            [python, "-c", _XANFIS_WORKER, str(data), ",".join(map(str, seeds))],
            capture_output=True,
            text=True,
            timeout=1800,
            check=False,
        )
    if proc.returncode != 0:
        return {"skipped": f"xanfis worker failed: {proc.stderr.strip()[-500:]}"}
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    runs = []
    for r in res["runs"]:
        pred = np.asarray(r["pred"])
        if pred.shape != z.shape or not np.all(np.isfinite(pred)):
            raise BenchmarkError(f"xanfis seed {r['seed']}: bad predictions")
        runs.append(
            {
                "seed": r["seed"],
                "seconds": r["seconds"],
                "rmse": float(np.sqrt(np.mean((pred - z) ** 2))),
            }
        )
    return {
        "case": "xanfis AnfisRegressor, 16 Gaussian rules, 250 full-batch epochs, sinc data",
        "version": res["version"],
        "runs": runs,
    }


def bench_anfis(args, rows: list[Row], extra: dict[str, Any]) -> None:
    _reset_peak()
    before = _rss_kb("VmRSS")
    e = bench_epoch_10k(args.repeats)  # raises on a failed check
    peak = _rss_kb("VmHWM")
    mb = (peak - before) / 1024.0 if peak and before else None
    rows.append(
        Row(
            "ANFIS",
            "hybrid epoch, 49 rules, 10k samples",
            "hedgedyn Anfis.fit (LSE + gradient), per epoch",
            [e["seconds_per_epoch_median"]],
            peak_mb=mb,
            counters={"epoch_ms_min": 1e3 * e["seconds_per_epoch_min"]},
            check=(
                f"median of {args.repeats} x 10 epochs (min {1e3 * e['seconds_per_epoch_min']:.1f}"
                f" ms); LSE vs numpy.linalg.lstsq {e['lse_max_abs_diff_vs_numpy']:.1e}; RMSE falls"
            ),
        )
    )
    s = bench_sinc(args.repeats)
    rows.append(
        Row(
            "ANFIS",
            "Jang sinc, 16 rules, 121 samples",
            "hedgedyn Anfis.fit, per epoch (250 epochs)",
            [s["seconds_median"] / 250],
            check=f"RMSE {s['final_rmse']:.1e} <= 0.01",
        )
    )
    x = bench_xanfis(args.xanfis_python, [42])
    if "skipped" in x:
        extra["xanfis"] = f"skipped: {x['skipped']}"
        return
    r = x["runs"][0]
    rows.append(
        Row(
            "ANFIS",
            "Jang sinc, 16 rules, 121 samples",
            f"xanfis {x['version']} AnfisRegressor (LSE + Adam, PyTorch), per epoch (250)",
            [r["seconds"] / 250],
            check=f"predictions finite; RMSE {r['rmse']:.2e}",
        )
    )


# ------------------------------------------------------------------------------ floor
def bench_floor(args, rows: list[Row], extra: dict[str, Any]) -> None:
    """Time of one model evaluation, compiled, mapped over the states of the PID run."""
    runs = extra.get("runs", {})
    if "PID" not in runs:
        return
    arm = hd.HydraulicArm.default()
    rf = arm.rates_function
    rates = compile_c(ca.Function("rates_only", rf.sx_in(), rf.call(rf.sx_in())))
    xs = runs["PID"]["rk4"].x
    us = runs["PID"]["rk4"].u
    N = xs.shape[0]
    F = rates.map(N)
    X, U, D = ca.DM(xs.T), ca.DM(us.T), ca.DM.zeros(arm.n_joints, N)
    ref_rates = np.array([arm.rates(xs[k], us[k]) for k in range(0, N, 997)])
    got = np.asarray(F(X, U, D)).T[::997]
    require(np.allclose(got, ref_rates, rtol=1e-10, atol=1e-9), "compiled rates differ")
    _, times, _ = measure(lambda: F(X, U, D), args.repeats)
    t_rates = statistics.median(times) / N
    fis = fuzzy_pid_fis()  # the FPID's system (its quantisation does not change the cost)
    Q = np.random.default_rng(1).uniform([-6, -3], [6, 3], (N, 2))
    want = fis.evaluate(Q[::997])
    QT = ca.DM(Q.T)
    floor: dict[str, Any] = {"rates_eval_us": t_rates * 1e6}
    for key, f in (
        ("fis_eval_us_vm_vector_form", fis.to_casadi()),
        ("fis_eval_us_c", fis.to_casadi(jit=True, vectorised=False)),  # the JIT loop's form
    ):
        G = f.map(N)
        d = float(np.max(np.abs(np.asarray(G(QT)).T[::997] - want)))
        require(d < 1e-12, f"compiled FIS ({key}) differs from Fis.evaluate by {d:.2e}")
        _, times, _ = measure(lambda G=G: G(QT), args.repeats)
        floor[key] = statistics.median(times) / N * 1e6
    extra["floor"] = floor
    t_fisj = floor["fis_eval_us_c"] * 1e-6
    samples = round(args.t_final / DT)
    for name in ("PID", "FPID"):
        wall = [r for r in _find(rows, "closed loop", "compiled + RK4 (C, JIT)") if r.case == name]
        if not wall:
            continue
        evals = wall[0].counters["rhs_evals"]
        fis_evals = 4 * samples if name == "FPID" else 0
        floor_s = evals * t_rates + fis_evals * t_fisj
        floor[name] = {
            "rhs_evals": evals,
            "fis_evals": fis_evals,
            "floor_s": floor_s,
            "wall_s": wall[0].wall,
            "wall_over_floor": wall[0].wall / floor_s,
        }


# ------------------------------------------------------------------------------ table1
def _table1_difference(path: Path, runs: dict[str, Any], engine: str) -> float:
    """Largest relative MAE/RMSE difference of a ``hedgedyn table1 --json`` file from the
    in-process runs of the closed-loop section on ``engine`` (every controller)."""
    metrics = json.loads(path.read_text())
    worst = 0.0
    for name in hd.paper.CONTROLLERS:
        require(name in metrics and "mae" in metrics[name], f"table1 has no {name} metrics")
        m = runs[name][engine].metrics()
        for key in ("mae", "rmse"):
            rel = np.abs(np.asarray(metrics[name][key], dtype=float) / getattr(m, key) - 1.0)
            worst = max(worst, float(np.nan_to_num(rel, nan=np.inf).max()))
    return worst


def _time_table1(cmd: list[str], repeats: int) -> list[float]:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        times.append(time.perf_counter() - t0)
        require(proc.returncode == 0, f"{' '.join(cmd[2:])} failed: {proc.stderr[-500:]}")
    return times


def bench_table1(args, rows: list[Row], extra: dict[str, Any]) -> None:
    """``hedgedyn table1`` in a fresh process (importing included), its JSON checked.

    The table is run for the closed-loop section's simulated time, so that its metrics can be
    checked against those runs: the default engine (``"continuous"``) must give the numbers of
    the in-process continuous runs (the same code, within 1e-6), ``--engine rk4`` those of the
    sampled IDAS loop within 1e-3 (relative). Two untimed runs first fill the caches (tuned
    gains, compiled libraries; the per-row evaluations are compiled on their second use), as
    a user's third call of the command finds them.
    """
    runs = extra["runs"]
    base = [sys.executable, "-m", "hedgedyn", "table1", "--no-progress"]
    base += ["--t-final", repr(float(args.t_final))]
    with tempfile.TemporaryDirectory(prefix="hedgedyn_bench_") as tmp:
        out = Path(tmp) / "table1.json"
        _time_table1([*base, "--json", str(out)], 2)
        times = _time_table1([*base, "--json", str(out)], max(1, args.repeats))
        same = _table1_difference(out, runs, "continuous")
        require(same < 1e-6, f"hedgedyn table1 differs from the in-process runs by {same:.2e}")
        vs = _table1_difference(out, runs, "python_idas")
        rows.append(
            Row(
                "table1",
                "hedgedyn table1 (fresh process)",
                "continuous (table1, default engine)",
                times,
                check=f"exit status 0; MAE/RMSE within {same:.1e} of the in-process continuous "
                f"runs, {vs:.1e} of the sampled loop (relative)",
            )
        )
        _time_table1([*base, "--engine", "rk4", "--json", str(out)], 2)
        times = _time_table1([*base, "--engine", "rk4", "--json", str(out)], args.repeats)
        worst = _table1_difference(out, runs, "python_idas")
    # The same bound as the docs and the rk4 engine's tests (measured ~9e-5 over 10 s).
    require(worst < 1e-3, f"rk4 Table 1 differs from IDAS by {worst:.2e} (relative)")
    extra["table1_compiled_vs_idas_max_rel"] = worst
    rows.append(
        Row(
            "table1",
            "same table (fresh process, JIT cache warm)",
            "compiled + RK4 (table1 --engine rk4)",
            times,
            check=f"MAE/RMSE within {worst:.1e} (relative) of the IDAS table",
        )
    )


#: Perturbation families whose runs keep the nominal plant (one compiled loop for all).
SWEEP_FAMILIES = ("nominal", "side", "step", "sinusoid", "noise", "sensor", "offset")


def bench_sweep(args, rows: list[Row], extra: dict[str, Any]) -> None:
    """In-process sweep throughput (issue 11: >= 500 runs of 10 s per minute).

    :func:`hedgedyn.studies.sweep.run_one` over a plan of every controller on the
    nominal-plant families (the default ``"rk4"`` sweep engine, which has the sensor models),
    after one warm pass (tuning and compiling are not counted). Checked first: every run
    succeeds and the nominal family's runs give the closed-loop section's rk4 metrics (the
    same code, within 1e-9 relative). The parameter family is reported separately (each of
    its plants is a new DAE to compile).
    """
    specs = sweep.plan_sweep(
        list(hd.paper.CONTROLLERS),
        SWEEP_FAMILIES,
        samples=args.sweep_samples,
        t_final=args.t_final,
    )
    first = [sweep.run_one(s) for s in specs]  # warm: tuning, compiled loops
    bad = [r["error"] for r in first if not r["success"]]
    require(not bad, f"{len(bad)} sweep runs failed, e.g. {bad[:1]}")
    runs = extra["runs"]
    for r in first:
        if r["family"] == "nominal":
            m = runs[r["controller"]]["rk4"].metrics()
            got = np.array([r[f"mae_{j + 1}"] for j in range(m.mae.size)])
            d = float(np.max(np.abs(got / m.mae - 1.0)))
            require(d < 1e-9, f"sweep nominal {r['controller']} differs by {d:.2e}")
    times = []
    for _ in range(max(1, args.slow_repeats)):
        t0 = time.perf_counter()
        for s in specs:
            sweep.run_one(s)
        times.append(time.perf_counter() - t0)
    per_min = 60.0 * len(specs) / statistics.median(times)
    extra["sweep_runs_per_minute"] = per_min
    rows.append(
        Row(
            "sweep",
            f"{len(specs)} runs of {args.t_final:g} s, {len(SWEEP_FAMILIES)} families",
            "in-process, rk4 engine",
            times,
            counters={"runs": len(specs), "runs_per_minute": round(per_min)},
            check="every run succeeded; nominal runs = the closed-loop rk4 runs (1e-9)",
        )
    )


# ------------------------------------------------------------------------------ report
SECTIONS: dict[str, Callable[..., None]] = {
    "closed_loop": bench_closed_loop,
    "rigid": bench_rigid,
    "fuzzy": bench_fuzzy,
    "anfis": bench_anfis,
    "floor": bench_floor,
    "table1": bench_table1,
    "sweep": bench_sweep,
}


def machine() -> dict[str, Any]:
    """The machine and the versions measured on."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import casadi as ca
    import pinocchio as pin
    import scipy

    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "cpu": model,
        "nproc": os.cpu_count(),
        "load_average_at_start": load,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": ca.__version__,
        "pinocchio": pin.__version__,
        "platform": platform.platform(),
    }


def _fmt_t(s: float) -> str:
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.1f} ms"
    return f"{s * 1e6:.2f} us"


def markdown(rows: list[Row], extra: dict[str, Any], info: dict[str, Any]) -> str:
    """The results as a markdown table (with the machine and the floor)."""
    out = [
        f"Machine: {info['cpu']}, {info['nproc']} cores (load average at start "
        f"{info['load_average_at_start']}); Python {info['python']}, CasADi {info['casadi']}, "
        f"Pinocchio {info['pinocchio']}, NumPy {info['numpy']}.",
        "",
        "| section | case | engine | wall (median) | min - max | runs | sim s / wall s | "
        "steps | RHS evals | peak MB | check |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d = r.as_dict()
        wall = _fmt_t(d["wall_s_median"])
        if "us_per_eval" in d:
            wall = f"{d['us_per_eval']:.2f} us/eval"
            spread = f"{min(r.times) * 1e6:.2f} - {max(r.times) * 1e6:.2f} us"
        else:
            spread = f"{_fmt_t(d['wall_s_min'])} - {_fmt_t(d['wall_s_max'])}"
        if r.scaled_to_s:
            wall += f" (from {r.simulated_s:g} s, scaled)"
        sps = f"{d['sim_s_per_wall_s']:.0f}" if "sim_s_per_wall_s" in d else ""
        steps = d.get("idas_steps") or d.get("solver_steps") or ""
        rhs = d.get("rhs_evals") or ""
        mb = f"{d['peak_mb']:.0f}" if d["peak_mb"] is not None else ""
        out.append(
            f"| {r.section} | {r.case} | {r.engine} | {wall} | {spread} | {len(r.times)} | "
            f"{sps} | {steps} | {rhs} | {mb} | {r.check} |"
        )
    fl = extra.get("floor")
    if fl:
        out += [
            "",
            f"Arithmetic floor: one compiled evaluation of the plant's right-hand side "
            f"{fl['rates_eval_us']:.2f} us; one 49-rule inference "
            f"{fl['fis_eval_us_c']:.2f} us (C), "
            f"{fl['fis_eval_us_vm_vector_form']:.2f} us (CasADi VM).",
        ]
        for name in ("PID", "FPID"):
            if name in fl:
                f = fl[name]
                out.append(
                    f"- {name}: {f['rhs_evals']} RHS + {f['fis_evals']} FIS evaluations -> floor "
                    f"{_fmt_t(f['floor_s'])}; compiled RK4 {_fmt_t(f['wall_s'])} = "
                    f"{f['wall_over_floor']:.1f}x the floor"
                )
    out += ["", "Targets (issues 6 and 11):", ""]
    out += [f"- {t}" for t in targets(rows, extra)]
    for key in ("rtb", "xanfis"):
        if key in extra:
            out.append(f"- {key}: {extra[key]}")
    return "\n".join(out) + "\n"


def _find(rows: list[Row], section: str, engine_start: str, case: str | None = None) -> list[Row]:
    return [
        r
        for r in rows
        if r.section == section
        and r.engine.startswith(engine_start)
        and (case is None or r.case.startswith(case))
    ]


def targets(rows: list[Row], extra: dict[str, Any]) -> list[str]:
    """Each target of issues 6 and 11 with the measured figure and whether it is met."""
    out = []

    def verdict(ok: bool) -> str:
        return "**met**" if ok else "**not met**"

    loops = _find(rows, "closed loop", "compiled + RK4 (C, JIT)")
    if loops:
        worst = max(loops, key=lambda r: r.wall)
        out.append(
            "10 s closed loop <= 0.2 s with every controller: "
            + ", ".join(f"{r.case} {_fmt_t(r.wall)}" for r in loops)
            + f" -> {verdict(worst.wall <= 0.2)}"
        )
        rtb = _find(rows, "rigid PD", "roboticstoolbox")
        if rtb:
            ratio = rtb[0].wall / worst.wall
            ours = _find(rows, "rigid PD", "hedgedyn")
            rigid = f"; rigid-only task {rtb[0].wall / ours[0].wall:.0f}x" if ours else ""
            out.append(
                f">= 30x faster than rtb fdyn (rigid only, {_fmt_t(rtb[0].wall)}): slowest "
                f"controller {ratio:.0f}x{rigid} -> {verdict(ratio >= 30)}"
            )
    fl = extra.get("floor", {})
    for name in ("PID", "FPID"):
        if name in fl:
            f = fl[name]
            out.append(
                f"within 10x of the arithmetic floor ({name}): {f['wall_over_floor']:.1f}x -> "
                f"{verdict(f['wall_over_floor'] <= 10)}"
            )
    for r in _find(rows, "table1", ""):
        out.append(
            f"hedgedyn table1 <= 2 s, {r.engine}: {_fmt_t(r.wall)} -> {verdict(r.wall <= 2)}"
        )
    # issue 11: the default engine
    cont = _find(rows, "closed loop", "continuous")
    if cont:
        limit = {r.case: (0.03 if r.case == "PID" else 0.05) for r in cont}
        out.append(
            "10 s Table 1 loop on the default engine <= 50 ms (PID <= 30 ms): "
            + ", ".join(f"{r.case} {_fmt_t(r.wall)}" for r in cont)
            + f" -> {verdict(all(r.wall <= limit[r.case] for r in cont))}"
        )
    agree = extra.get("continuous_vs_sampled_max_rel")
    if agree:
        worst = max(agree.values())
        out.append(
            "engines agree: every Table 1 MAE/RMSE of the default engine within 1 % of the "
            f"sampled IDAS loop: largest {100 * worst:.2f} % -> {verdict(worst <= 0.01)}"
        )
    for r in _find(rows, "table1", "continuous"):
        out.append(
            f"hedgedyn table1 end to end <= 1.5 s (default engine, fresh process): "
            f"{_fmt_t(r.wall)} -> {verdict(r.wall <= 1.5)}"
        )
    if "sweep_runs_per_minute" in extra:
        rate = extra["sweep_runs_per_minute"]
        out.append(
            f"sweep of 10 s runs >= 500 runs/min in-process: {rate:.0f} runs/min -> "
            f"{verdict(rate >= 500)}"
        )
    fz = {r.engine + " / " + r.case: r for r in rows if r.section == "fuzzy"}
    sk = [r for k, r in fz.items() if k.startswith("scikit-fuzzy")]
    for k, r in fz.items():
        if k.startswith("scikit-fuzzy") or "us_per_eval" not in r.counters:
            continue
        us = r.counters["us_per_eval"]
        ratio = f", {sk[0].counters['us_per_eval'] / us:.0f}x scikit-fuzzy" if sk else ""
        out.append(
            f"fuzzy <= 28 us per evaluation, {k}: {us:.2f} us{ratio} -> {verdict(us <= 28)}"
        )
    for r in _find(rows, "ANFIS", "hedgedyn", "hybrid epoch"):
        out.append(
            f"ANFIS hybrid epoch (10k samples, 49 rules) <= 50 ms: {_fmt_t(r.wall)} -> "
            f"{verdict(r.wall <= 0.05)}"
        )
    return out


def run_suite(args: argparse.Namespace) -> tuple[list[Row], dict[str, Any]]:
    """Run the selected sections; return the rows and the extra findings."""
    rows: list[Row] = []
    extra: dict[str, Any] = {}
    order = [s for s in SECTIONS if s in args.sections]
    if any(n in order for n in ("floor", "table1", "sweep")) and "closed_loop" not in order:
        order.insert(0, "closed_loop")
    for name in order:
        t0 = time.perf_counter()
        SECTIONS[name](args, rows, extra)
        print(f"[bench] {name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return rows, extra


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``python benchmarks/perf.py`` to ``parser``."""
    parser.add_argument(
        "--sections",
        nargs="+",
        choices=list(SECTIONS),
        default=list(SECTIONS),
        help="what to measure (default: everything)",
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of fast cases")
    parser.add_argument(
        "--slow-repeats", type=int, default=3, help="timed runs of cases slower than ~1 s"
    )
    parser.add_argument("--t-final", type=float, default=T_FINAL, help="simulated time, s")
    parser.add_argument(
        "--sweep-samples", type=int, default=2, help="scenarios per family of the sweep section"
    )
    parser.add_argument(
        "--pinocchio-window",
        type=float,
        default=1.0,
        help="simulated s of the Pinocchio runs (scaled to 10 s)",
    )
    parser.add_argument(
        "--scipy-window",
        type=float,
        default=1.0,
        help="simulated s of the SciPy baseline (scaled)",
    )
    parser.add_argument(
        "--rtb-window", type=float, default=0.1, help="simulated s of the rtb fdyn run (scaled)"
    )
    parser.add_argument(
        "--rtb-python",
        default=os.environ.get("HEDGEDYN_RTB_PYTHON"),
        help="interpreter with roboticstoolbox-python (if not importable here)",
    )
    parser.add_argument(
        "--xanfis-python",
        default=os.environ.get("HEDGEDYN_XANFIS_PYTHON"),
        help="interpreter with xanfis",
    )
    parser.add_argument("--json", type=Path, default=Path("bench.json"), help="JSON output")
    parser.add_argument(
        "--markdown", type=Path, default=Path("bench.md"), help="markdown table output"
    )


def bench_command(args: argparse.Namespace) -> int:
    """Run the suite, print the markdown table, write the JSON and markdown files."""
    if args.repeats < 1 or args.slow_repeats < 1:
        raise ValueError(
            f"--repeats and --slow-repeats must be >= 1, got {args.repeats}, {args.slow_repeats}"
        )
    info = machine()
    rows, extra = run_suite(args)
    text = markdown(rows, extra, info)
    print(text)
    payload = {
        "machine": info,
        "rows": [r.as_dict() for r in rows],
        "extra": {k: v for k, v in extra.items() if k != "runs"},
    }
    args.json.write_text(json.dumps(payload, indent=2, default=str) + "\n")
    args.markdown.write_text(text)
    print(f"wrote {args.json} and {args.markdown}")
    return 0
