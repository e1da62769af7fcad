r"""The ``"continuous"`` engine: the whole closed loop in the DAE, one IDAS call per 1 s segment.

The controller's continuous-time law (:class:`~hedgedyn.control.ContinuousLaw`) and the
reference (as a CasADi expression of the DAE's time) enter the plant's DAE, its states
(integrators, filters) are added to the plant's, and IDAS integrates the run with outputs on
the ``dt`` grid, in segments of :data:`~hedgedyn.simulation.budget.SEGMENT_TIME` (1 s) of
simulated time, one call each, the states and the algebraic accelerations carried over (between
them the run's budgets and Ctrl-C are checked: :mod:`~hedgedyn.simulation.budget`):

.. math::

    \dot x = f\bigl(x, z, \kappa(x_c, t, r(t), y(x), p), \tau_d(t)\bigr), \quad
    0 = g\bigl(x, z, \kappa(\cdot), \tau_d(t)\bigr), \quad
    \dot x_c = \phi(x_c, t, r(t), y(x), p).

This is what the seed paper's Simulink model with continuous PID blocks computes (section 5),
and what the design card asks for: the controller comparison integrated by IDAS. IDAS no
longer restarts at every 1 ms sample (the input is a continuous function of the state), so a
10 s run takes thousands of steps instead of the sampled loop's ~135,000 (the restarts at the
nine segment boundaries of a 10 s run add 5-22 % to them: ``docs/theory/performance.rst``,
"Budgets").

The reference must provide ``reference.casadi(t, order=2)`` (as
:class:`~hedgedyn.kinematics.QuinticTrajectory` does); any other reference is sampled on the
output grid and interpolated linearly. A smooth disturbance (``disturbance.smooth`` true and
``disturbance.casadi(t)``, e.g. :class:`~hedgedyn.simulation.signals.SinusoidDisturbance`)
enters as an expression; any other is sampled on the grid and held piecewise constant over each
sample (IDAS's piecewise-constant input ``u``), so a step jumps at a sample where IDAS restarts
instead of inside a step, which stalls it.

Differences from the sampled engines (``docs/theory/performance.rst`` measures them): the
controller acts continuously instead of holding its output for 1 ms, and a PID's derivative and
a gain schedule's ``ec`` are the exact error rate instead of a backward difference.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._jit import c_compiler, compile_function, evaluate_dense, map_rows, scratch_dir
from hedgedyn._native import Interrupts, captured_stderr, idas_diagnostic, interruptible
from hedgedyn.control import ContinuousLaw
from hedgedyn.errors import (
    BudgetError,
    InputError,
    SimulationError,
    SolverError,
    UnsupportedControllerError,
)
from hedgedyn.plant import IdasOptions, check_tolerance_length
from hedgedyn.simulation.budget import SEGMENT_TIME, RunBudget
from hedgedyn.simulation.grid import (
    disturbance_samples,
    first_failure,
    kept_rows,
    prepare_run,
    unpack_states,
)
from hedgedyn.simulation.result import SimulationResult

__all__ = [
    "DEFAULT_OPTIONS",
    "closed_loop_dae",
    "consistent_accelerations",
    "controller_continuous_law",
    "segment_samples",
    "simulate_continuous",
]

#: The engine's IDAS options when none are given: :class:`~hedgedyn.plant.IdasOptions`'s
#: defaults but a looser absolute tolerance on the algebraic accelerations, 1e-3 rad/s^2
#: instead of 1e-5. The accelerations are not integrated (each step solves for them from the
#: states), so their tolerance only asks that IDAS predict them well from step to step; at
#: 1e-5 rad/s^2 that prediction limited the step wherever the joints accelerate or brake (top
#: case, PID: 1.75-3 s and 8.5-9.25 s of the trajectory held 40 % of the steps and most of
#: the 276 error-test failures), and the Table 1 runs took 1.3-1.4x more steps. With 1e-3
#: every Table 1 MAE and RMSE stays within 1.2e-3 relative of the same loop at rtol 1e-10 (it
#: was within 2.7e-3 at 1e-5); values from 1e-5 to 10 rad/s^2 gave the same metrics to 3e-3
#: (``benchmarks/continuous_tolerances.py``; ``docs/theory/performance.rst``, "Tolerances of
#: the continuous engine"). Options given to the engine replace these whole: to keep this
#: tolerance, start from ``dataclasses.replace(DEFAULT_OPTIONS, reltol=...)``.
DEFAULT_OPTIONS = IdasOptions(atol_acceleration=1e-3)

#: Compiled closed loops kept per plant structure (the oldest is dropped beyond it).
_MAX_LOOPS = 32

#: IDAS statistics reported in the result.
_STATS = ("nsteps", "nfevals", "nlinsetups", "netfails", "nniters", "nncfails")


def _no_disturbance(t: Any) -> Any:
    # no disturbance: zeros in the graph (a piecewise-constant input would cost IDAS ~2x)
    return 0.0


def controller_continuous_law(controller: Any) -> ContinuousLaw:
    """The controller's :class:`~hedgedyn.control.ContinuousLaw`, or a clear error.

    Raises
    ------
    hedgedyn.errors.UnsupportedControllerError
        If the controller has no ``continuous_law()``.
    """
    make = getattr(controller, "continuous_law", None)
    if make is None:
        raise UnsupportedControllerError(
            f"controller {getattr(controller, 'name', type(controller).__name__)!r} has no "
            "continuous_law(), which the 'continuous' engine needs; run it with "
            "engine='sampled' or 'rk4', or give it a ContinuousLaw"
        )
    law = make()
    if not isinstance(law, ContinuousLaw):
        raise UnsupportedControllerError(
            f"continuous_law() must return a hedgedyn.control.ContinuousLaw, got "
            f"{type(law).__name__}"
        )
    return law


def _symbolic_reference(
    reference: Any, t: Any, grid_t: NDArray[np.float64], r_samples: Any
) -> Any:
    make = getattr(reference, "casadi", None)
    if make is not None:
        return ca.vertcat(*make(t, order=2))
    # sampled on the output grid, linear in between (exact at the samples)
    lut = ca.interpolant("reference", "linear", [grid_t], np.asarray(r_samples).ravel(order="F"))
    return lut(t)


def closed_loop_dae(
    plant: Any,
    law: ContinuousLaw,
    reference: Any,
    grid_t: NDArray[np.float64],
    r_samples: NDArray[np.float64],
    *,
    disturbance_expr: Callable[[Any], Any] | None = None,
) -> tuple[dict[str, Any], int]:
    """The closed-loop DAE for ``casadi.integrator``, and the number of controller states.

    Keys ``x`` (plant states, then controller states), ``z``, ``t``, ``p`` (the law's
    parameters, then the plant's :attr:`~hedgedyn.plant.HydraulicArm.parameter_vector`),
    ``u`` (the disturbance, piecewise constant; absent if ``disturbance_expr`` is given),
    ``ode``, ``alg``.
    """
    n = plant.n_joints
    if law.n_u != n:
        raise InputError(f"the controller has {law.n_u} outputs, the plant {n} joints")
    base = plant.structure.dae
    S = type(base["x"])
    x_p, z, p_plant, theta = base["x"], base["z"], base["p"], base["theta"]
    u_sym, d_sym = p_plant[:n], p_plant[n:]
    t = S.sym("t")
    n_c = law.x0.size
    x_c = S.sym("x_c", n_c)
    p_law = S.sym("p_law", law.p.size)
    r = _symbolic_reference(reference, t, grid_t, r_samples)
    y = plant.structure.outputs(x_p, theta)
    u, x_c_dot, _ = law.function(x_c, t, r, y, p_law)
    # the plant's parameters follow the law's: one compiled loop for every plant of the
    # structure (:class:`hedgedyn.plant.PlantStructure`)
    dae: dict[str, Any] = {
        "x": ca.vertcat(x_p, x_c),
        "z": z,
        "t": t,
        "p": ca.vertcat(p_law, theta),
    }
    if disturbance_expr is not None:
        d_value = disturbance_expr(t)
        ode, alg = ca.substitute([base["ode"], base["alg"]], [u_sym, d_sym], [u, d_value])
    else:
        d_in = S.sym("tau_d", n)
        ode, alg = ca.substitute([base["ode"], base["alg"]], [u_sym, d_sym], [u, d_in])
        dae["u"] = d_in
    dae["ode"] = ca.vertcat(ode, x_c_dot)
    dae["alg"] = alg
    return dae, n_c


def simulate_continuous(
    plant: Any,
    controller: Any,
    reference: Callable[..., Any],
    *,
    t_final: float,
    dt: float,
    x0: ArrayLike | None = None,
    disturbance: Callable[[float], ArrayLike] | None = None,
    options: IdasOptions | None = None,
    jit: bool | str = "auto",
    raise_on_failure: bool = True,
    max_steps: int | None = None,
    max_wall_time: float | None = None,
) -> SimulationResult:
    """Simulate the continuous-time closed loop with IDAS, outputs every ``dt``.

    The run is integrated in segments of :data:`~hedgedyn.simulation.budget.SEGMENT_TIME`
    (1 s) of simulated time, one IDAS call each, the states and the algebraic accelerations
    carried over: between segments the budgets and Ctrl-C are checked
    (:mod:`~hedgedyn.simulation.budget`). The first call starts from consistent algebraic
    values, the plant's accelerations at the initial state under the law's first output
    (:func:`consistent_accelerations`), so IDAS's initial-condition search starts converged.

    Parameters
    ----------
    plant : HydraulicArm
    controller : Controller
        Must provide ``continuous_law()``.
    reference : callable
        ``reference(t) -> (q, qd, qdd)``; with ``reference.casadi(t)`` it enters the DAE
        exactly, otherwise linearly interpolated between the grid samples.
    t_final, dt : float
        Simulated time and output period (s).
    x0 : array_like, optional
        Initial plant state (the plant's equilibrium at the reference's start by default);
        the controller's states start at its law's ``x0``.
    disturbance : callable, optional
        ``disturbance(t) -> tau_d`` (N m); ``disturbance.casadi(t)`` if it has one, else held
        piecewise constant over each output interval.
    options : IdasOptions, optional
        IDAS tolerances (default :data:`DEFAULT_OPTIONS`; ``max_num_steps`` is per output
        interval). Given options replace the defaults whole, the accelerations' 1e-3 rad/s^2
        too: ``dataclasses.replace(DEFAULT_OPTIONS, ...)`` keeps it. Its
        ``jit`` field is not used here: see ``jit``.
    jit : bool or "auto"
        Generate the closed-loop DAE and its Jacobian to C, compile it once and cache it on
        disk (:func:`hedgedyn._jit.compile_function`); ``"auto"``: when a C compiler is present
        and the plant is fully symbolic. The first run of a new controller structure compiles
        (seconds); later runs, in any process, load the library.
    raise_on_failure : bool
        Raise on failure (default); otherwise return the samples up to it, ``success=False``.
    max_steps : int, optional
        IDAS steps of the whole run, checked after every segment (default:
        :data:`~hedgedyn.simulation.budget.DEFAULT_STEPS_PER_SAMPLE` per sample).
    max_wall_time : float, optional
        Wall-clock seconds the integration may take (no limit by default), checked after
        every segment.

    Returns
    -------
    SimulationResult
        ``u`` and the logs are the law evaluated at the output times; ``stats`` holds
        ``engine`` (``"continuous"``), IDAS's counters summed over the segments and
        ``segments`` (the IDAS calls).

    Raises
    ------
    hedgedyn.errors.UnsupportedControllerError
        If the controller has no continuous law.
    hedgedyn.errors.SimulationError
        If IDAS fails (its message and, where IDAS states it, the time), a state becomes
        non-finite, or a cylinder leaves its stroke; :class:`~hedgedyn.errors.BudgetError`
        if a budget is used up (the time reached).
    KeyboardInterrupt
        On Ctrl-C, as itself (never as a simulation failure).
    """
    with interruptible() as interrupts:
        return _simulate_continuous(
            plant,
            controller,
            reference,
            interrupts,
            t_final=t_final,
            dt=dt,
            x0=x0,
            disturbance=disturbance,
            options=options,
            jit=jit,
            raise_on_failure=raise_on_failure,
            max_steps=max_steps,
            max_wall_time=max_wall_time,
        )


def consistent_accelerations(
    plant: Any,
    law: ContinuousLaw,
    x0: NDArray[np.float64],
    r0: NDArray[np.float64],
    tau_d0: ArrayLike,
) -> NDArray[np.float64]:
    """The algebraic accelerations (rad/s^2) consistent with the closed loop's initial state.

    The plant's ``acceleration(x0, u0, tau_d0)`` under the law's first output
    ``u0 = law(x_c0, 0, r0, y(x0), p)``: IDAS's initial-condition calculation (``calc_ic``)
    then starts from a root of the algebraic equation and converges at its first Newton
    iterate. (The algebraic equation is linear in the accelerations, so even from zeros the
    search is one Newton step; given consistent values it needs no line search, the loop that
    hung when its weights were not finite.) Zeros if the plant has no ``acceleration`` or the
    values are not finite (IDAS's search then starts from there, as it did before).
    """
    n = plant.n_joints
    accel = getattr(plant, "acceleration", None)
    if accel is None:
        return np.zeros(n)
    y0 = plant.outputs(x0)
    u0 = np.asarray(law.function(law.x0, 0.0, r0, y0, law.p)[0], dtype=float).ravel()
    z0 = np.asarray(accel(x0, u0, np.asarray(tau_d0, dtype=float).ravel()), dtype=float)
    return z0 if z0.shape == (n,) and np.all(np.isfinite(z0)) else np.zeros(n)


def _simulate_continuous(
    plant: Any,
    controller: Any,
    reference: Callable[..., Any],
    interrupts: Interrupts,
    *,
    t_final: float,
    dt: float,
    x0: ArrayLike | None,
    disturbance: Callable[[float], ArrayLike] | None,
    options: IdasOptions | None,
    jit: bool | str,
    raise_on_failure: bool,
    max_steps: int | None,
    max_wall_time: float | None,
) -> SimulationResult:
    law = controller_continuous_law(controller)
    grid = prepare_run(plant, controller, reference, t_final=t_final, dt=dt, x0=x0)
    t = grid.t
    n = plant.n_joints
    n_samples = t.size - 1
    budget = RunBudget.of(max_steps, max_wall_time, n_samples)
    options = options or DEFAULT_OPTIONS
    plant.check_stroke(grid.x0[:n], 0.0)
    if disturbance is None:
        d_expr: Any = _no_disturbance
    elif getattr(disturbance, "smooth", False):
        d_expr = getattr(disturbance, "casadi", None)
    else:
        # a jump (a step) inside the DAE stalls IDAS: held on the grid, the integrator
        # restarts at the sample where it changes
        d_expr = None
    dist = None if d_expr is not None else disturbance_samples(disturbance, t, n)
    if jit not in (True, False, "auto"):
        raise InputError(f"jit must be True, False or 'auto', got {jit!r}")
    # Generated C needs an SX plant (a Pinocchio-in-the-loop plant calls Python) and a compiler.
    can_jit = plant.symbol_type is ca.SX and c_compiler() is not None
    if jit is True and not can_jit:
        raise InputError(
            "jit=True needs a C compiler and a fully symbolic (SX) plant; use jit=False"
        )
    use_jit = bool(can_jit if jit == "auto" else jit)
    if first_failure(plant, t[:1], grid.x0[None, :]) is not None:
        # x0 itself leaves physics: reported at t = 0 without asking IDAS, which would fail
        # on it at a time that says nothing
        xa0 = np.concatenate([grid.x0, law.x0])[None, :]
        st0 = {**dict.fromkeys(_STATS, 0), "segments": 0}
        return _result(
            plant, law, controller, grid, use_jit, xa0, st0, None, "IdasInterface",
            raise_on_failure=raise_on_failure,
        )  # fmt: skip
    segment = segment_samples(float(dt), n_samples)
    loops, _ = _integrator(plant, law, reference, grid, options, d_expr, use_jit, segment)
    xa = np.empty((t.size, grid.x0.size + law.x0.size))
    xa[0] = np.concatenate([grid.x0, law.x0])
    tau_d0 = dist[0] if dist is not None else np.asarray(ca.DM(d_expr(0.0)), dtype=float).ravel()
    z = consistent_accelerations(plant, law, grid.x0, grid.r[0], np.broadcast_to(tau_d0, (n,)))
    st = dict.fromkeys(_STATS, 0)
    failure: SimulationError | None = None
    k0, segments = 0, 0
    budget.start()
    while k0 < n_samples:
        length = min(segment, n_samples - k0)
        F = loops[length]
        names = F.name_in()
        p_run = np.concatenate([law.p, plant.parameter_vector])  # the law's, then the plant's
        values = {"x0": xa[k0], "z0": z, "p": np.append(p_run, t[k0])}
        if "u" in names and F.numel_in(names.index("u")) > 0:
            assert dist is not None  # a piecewise-constant input only when sampled
            values["u"] = dist[k0 : k0 + length].T
        args = [values.get(name, np.zeros(F.numel_in(i))) for i, name in enumerate(names)]
        seg_st: dict[str, Any] = {}
        try:
            with captured_stderr() as err:
                outs = evaluate_dense(F, *args, stats=seg_st)
            outs = dict(zip(F.name_out(), outs, strict=True))
        except SolverError as exc:
            interrupts.check()
            # IDAS stopped at the time its diagnostics name, or its tcur (both from the
            # segment's start): the rows before it are valid
            reached, said = idas_diagnostic(err.text)
            tcur = float(exc.stats.get("tcur", math.nan))
            local = reached if reached is not None else tcur
            t_fail = float(t[k0]) + local if math.isfinite(local) and local >= 0 else float(t[k0])
            message = str(exc).split(" failed: ", 1)[-1]
            failure = SimulationError(f"IDAS: {said} ({message})" if said else message, t_fail)
            failure.__cause__ = exc
            _add_stats(st, exc.stats)
            n_ok = int(np.searchsorted(t[k0 + 1 : k0 + length + 1], t_fail, side="right"))
            if exc.partial:
                xf = np.asarray(exc.partial[F.name_out().index("xf")])[:n_ok]
                xa[k0 + 1 : k0 + 1 + n_ok] = xf
            else:
                n_ok = 0
            k0 += n_ok
            break
        interrupts.check()
        if err.text:
            sys.stderr.write(err.text)  # a successful call's diagnostics are not ours to drop
        _add_stats(st, seg_st)
        segments += 1
        xa[k0 + 1 : k0 + length + 1] = outs["xf"]
        z = outs["zf"][-1]
        k0 += length
        why = budget.exceeded(int(st["nsteps"])) if k0 < n_samples else None
        if why is not None:
            failure = BudgetError(why, float(t[k0]))
            break
    return _result(
        plant,
        law,
        controller,
        grid,
        use_jit,
        xa[: k0 + 1],
        {**st, "segments": segments},
        failure,
        F.class_name(),
        raise_on_failure=raise_on_failure,
    )


def segment_samples(dt: float, n_samples: int) -> int:
    """Output intervals per segment of the continuous engine: ``SEGMENT_TIME / dt``, at least
    one, at most the run."""
    return int(min(max(1, round(SEGMENT_TIME / dt)), max(n_samples, 1)))


def _add_stats(total: dict[str, int], st: dict[str, Any]) -> None:
    for key in _STATS:
        total[key] += int(st.get(key, 0) or 0)


def _result(
    plant: Any,
    law: ContinuousLaw,
    controller: Any,
    grid: Any,
    use_jit: bool,
    xa: NDArray[np.float64],
    st: dict[str, Any],
    failure: SimulationError | None,
    solver: str,
    *,
    raise_on_failure: bool = False,
) -> SimulationResult:
    """The result of the rows ``xa`` (plant and controller states) on the grid's first times.

    ``failure``: why the run stopped before the grid's end (None if it did not); a sample
    that left physics before it is reported instead (the first failure), raised with
    ``raise_on_failure``.
    """
    t = grid.t[: xa.shape[0]]
    n_c = law.x0.size
    keep, success = slice(0, t.size), failure is None
    message = "" if failure is None else str(failure)
    fail = first_failure(plant, t, xa[:, : plant.n_states])
    if fail is None and not np.all(np.isfinite(xa)):
        k = int(np.argmin(np.all(np.isfinite(xa), axis=1)))
        fail = (k, SimulationError("a controller state became non-finite", float(t[k])))
    if fail is not None:
        k, err = fail
        if raise_on_failure:
            raise err
        keep, success, message = kept_rows(xa, k), False, str(err)
    elif failure is not None and raise_on_failure:
        raise failure
    t = t[keep]
    xs, xc = xa[keep, : plant.n_states], xa[keep, plant.n_states :]
    y = plant.outputs(xs)
    u, _, log = map_rows(
        law.function, xc, t[:, None], grid.r[keep], y, law.p, shared=(4,), jit=use_jit
    )
    parts = unpack_states(plant, xs, u)
    return SimulationResult(
        t=t,
        q=parts["q"],
        qd=parts["qd"],
        q_ref=grid.q_ref[keep],
        qd_ref=grid.qd_ref[keep],
        u=u,
        x=xs,
        logs=law.unpack_log(log),
        signals={key: val for key, val in parts.items() if key not in ("q", "qd")},
        stats={
            "engine": "continuous",
            "solver": solver,
            "controller_states": int(n_c),
            "samples": int(t.size - 1),
            **{k: int(st.get(k, 0)) for k in _STATS},
            "segments": int(st.get("segments", 0)),
        },
        success=success,
        message=message,
        controller=str(getattr(controller, "name", type(controller).__name__)),
    )


def _integrator(
    plant: Any,
    law: ContinuousLaw,
    reference: Any,
    grid: Any,
    options: IdasOptions,
    d_expr: Any,
    jit: bool,
    segment: int,
) -> tuple[dict[int, ca.Function], int]:
    """The closed-loop IDAS integrators of the grid's segments, by length, cached on the
    plant's structure (every plant of the structure shares them: its parameters are inputs).

    Each integrates ``length`` output intervals from time 0; the DAE's time is ``t + t0``,
    ``t0`` (the segment's start, s) the last entry of ``p``, so one integrator serves every
    segment of its length (a run of ``segment`` intervals per segment needs one or two).

    With ``jit`` the DAE and its Jacobian are generated to C and compiled once
    (:func:`hedgedyn._jit.compile_function`, cached on disk across processes), and IDAS calls
    the compiled library; otherwise IDAS evaluates the DAE in CasADi's virtual machine.
    """
    t = grid.t
    has_ref = getattr(reference, "casadi", None) is not None
    ref_key = getattr(reference, "cache_key", None) if has_ref else "sampled"
    key = (
        id(law.function),
        # an exact reference is part of the graph: cache it by its cache_key (equal keys,
        # equal expressions) or else by identity (kept alive below)
        ref_key if ref_key is not None else id(reference),
        t.size,
        float(t[1] - t[0]),
        options,
        id(d_expr),
        jit,
        segment,
    )
    key = ("continuous", *key)
    cache: dict[tuple, tuple[Any, ...]] = plant.structure.loops
    hit = cache.get(key)
    same_ref = hit is not None and (ref_key is not None or hit[2] is reference)
    if hit is not None and hit[1] is law.function and same_ref and hit[3] is d_expr:
        return hit[0], hit[4]
    dae, n_c = closed_loop_dae(plant, law, reference, t, grid.r, disturbance_expr=d_expr)
    opts = plant.integrator_options(options)
    for k in ("jit", "compiler", "jit_name", "jit_cleanup", "jit_options"):
        opts.pop(k, None)
    abstol = list(opts["abstolv"])
    nx = plant.n_states
    opts["abstolv"] = abstol[:nx] + [float(a) for a in law.atol] + abstol[nx:]
    check_tolerance_length(
        opts["abstolv"],
        dae["x"].numel() + dae["z"].numel(),
        f"the closed loop of {type(plant).__name__} and {law.x0.size} controller states",
    )
    S = type(dae["x"])
    u_in = dae.get("u", S(0, 1))
    t0 = S.sym("t0")  # the segment's start: the DAE's time is t0 + t
    ode, alg = ca.substitute([dae["ode"], dae["alg"]], [dae["t"]], [dae["t"] + t0])
    oracle = ca.Function(
        "closed_loop_dae",
        [dae["t"], dae["x"], dae["z"], ca.vertcat(dae["p"], t0), u_in],
        [ode, alg, S(0, 1), S(0, 1)],
        ["t", "x", "z", "p", "u"],
        ["ode", "alg", "quad", "zero"],
    )
    if jit:
        oracle = compile_function(oracle, with_jacobian=True)
    n_samples, dt = t.size - 1, float(t[1] - t[0])
    lengths = {min(segment, n_samples), n_samples % segment or segment}
    with scratch_dir():
        F = {
            m: ca.integrator(
                "closed_loop", "idas", oracle, 0.0, (dt * np.arange(1, m + 1)).tolist(), opts
            )
            for m in sorted(lengths)
        }
    if len(cache) >= _MAX_LOOPS:  # the structure lives for the process: keep the newest
        cache.pop(next(iter(cache)))
    cache[key] = (F, law.function, reference, d_expr, n_c)
    return F, n_c
