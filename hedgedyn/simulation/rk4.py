r"""The ``"rk4"`` engine: the whole sampled closed loop as one compiled CasADi Function.

The ``"sampled"`` engine (:func:`hedgedyn.simulation.sampled.simulate_sampled`) drives the
plant from Python, one IDAS call per 1 ms sample; IDAS restarts at every sample (the input
jumps), so a 10 s run costs a few seconds. :func:`simulate_rk4` builds the controller's
:class:`~hedgedyn.control.DiscreteLaw` and one sample of the plant into a single CasADi step

.. math:: (x_{k+1}, s_{k+1}) = \Phi(x_k, s_k, t_k, r_k, \tau_{d,k}), \qquad
          u_k = \kappa(s_k, t_k, r_k, y(x_k), p)

and runs it over all samples with ``Function.mapaccum``, so the loop runs in compiled C (or
CasADi's virtual machine) without Python in between. The plant sample is either

- ``integrator="rk4"`` (default): ``substeps`` classical Runge-Kutta steps of the explicit ODE
  form (:attr:`hedgedyn.plant.HydraulicArm.rates_function`) with the input held. The plant's
  fastest modes (friction at rest, about -1900 1/s; hydraulic resonances, about 60-120 rad/s)
  are inside RK4's stability region at :math:`h = 0.5` ms (:math:`|h\lambda| < 1 < 2.78`);
  ``tests/test_simulation_rk4.py`` checks the trajectories and the Table 1 metrics against the
  IDAS loop within stated tolerances. A fixed-step method is what the paper's Simulink model
  most likely used too. The number of substeps is an input of the compiled loop (the loop
  holds :func:`substep_capacity` conditional substeps and takes the first ``substeps``), so a
  stiffer plant of the same structure, which :func:`stable_substeps` gives more, runs on the
  loop already compiled.
- ``integrator="idas"``: the same IDAS integrator as the sampled engine called inside the
  graph: the same numbers as the Python loop (to rounding), without Python overhead, but still
  bound by IDAS's restarts.

Any controller with a ``discrete_law()`` runs here (PID, FPID, ANFIS-PID, a
:class:`~hedgedyn.control.LawController`); others raise
:class:`~hedgedyn.errors.UnsupportedControllerError`. Sensor models (``measurement``) are not
supported; failures are detected after the run (non-finite states or a cylinder outside its
stroke raise :class:`~hedgedyn.errors.SimulationError` with the first offending time).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from hedgedyn._jit import c_compiler, compile_function, evaluate_dense
from hedgedyn._native import Interrupts, captured_stderr, idas_diagnostic, interruptible
from hedgedyn.control import DiscreteLaw
from hedgedyn.errors import (
    BudgetError,
    InputError,
    SimulationError,
    SolverError,
    UnsupportedControllerError,
)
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
    "MIN_SUBSTEP_CAPACITY",
    "RK4_STABLE_RADIUS",
    "compiled_loop",
    "controller_law",
    "simulate_rk4",
    "stable_substeps",
    "substep_capacity",
]

Integrator = Literal["rk4", "idas"]


#: The smallest number of RK4 substeps a compiled loop holds (see :func:`substep_capacity`).
MIN_SUBSTEP_CAPACITY: int = 8


def substep_capacity(substeps: int) -> int:
    """How many RK4 substeps the compiled loop for ``substeps`` holds.

    The number of substeps actually taken is an input of the loop (a plant's parameters set
    it: :func:`stable_substeps`), so the compiled step holds a fixed number of conditional
    substeps and takes the first ``substeps`` of them: the power of two at or above
    ``substeps``, at least :data:`MIN_SUBSTEP_CAPACITY`. One loop serves every count up to 8,
    the next every count up to 16, and so on.
    """
    return max(MIN_SUBSTEP_CAPACITY, 1 << (int(substeps) - 1).bit_length())


def _rk4_substeps(arm, dt: float, capacity: int) -> ca.Function:
    """``step(x, u, tau_d, theta, n) -> x_next``: ``n <= capacity`` RK4 steps of ``dt / n``.

    Each of the ``capacity`` substeps is a CasADi ``Function.conditional`` (a switch that
    evaluates only the branch it takes): the RK4 step while its index is below ``n``, the
    identity after. The substeps taken are the same arithmetic as ``n`` unrolled ones (equal
    to the last bit; tests/test_simulation_rk4.py checks it against a NumPy RK4), and the
    skipped ones cost a copy of the state.
    """
    n = arm.n_joints
    nx = arm.n_states
    st = arm.structure
    x, u, d = ca.SX.sym("x", nx), ca.SX.sym("u", n), ca.SX.sym("d", n)
    th, h = ca.SX.sym("theta", st.n_parameters), ca.SX.sym("h")
    # One call node per stage (never_inline): the generated C holds the rates once.
    f = ca.Function(
        "rates",
        [x, u, d, th],
        [st.rates(x, u, d, th)],
        ["x", "u", "tau_d", "theta"],
        ["xdot"],
        {"never_inline": True},
    )
    k1 = f(x, u, d, th)
    k2 = f(x + 0.5 * h * k1, u, d, th)
    k3 = f(x + 0.5 * h * k2, u, d, th)
    k4 = f(x + h * k3, u, d, th)
    rk4 = ca.Function(
        "rk4_substep", [x, u, d, th, h], [x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)]
    )
    hold = ca.Function("rk4_hold", [x, u, d, th, h], [x])
    maybe = ca.Function.conditional("rk4_maybe", [hold], rk4)  # index 0: hold, else: rk4
    xm, um, dm = ca.MX.sym("x", nx), ca.MX.sym("u", n), ca.MX.sym("d", n)
    thm, count = ca.MX.sym("theta", st.n_parameters), ca.MX.sym("n")
    hm = dt / count
    xs = xm
    for i in range(int(capacity)):
        xs = maybe(ca.if_else(i < count, 1, 0), xs, um, dm, thm, hm)
    return ca.Function(
        f"rk4_substeps_{capacity}",
        [xm, um, dm, thm, count],
        [xs],
        ["x", "u", "tau_d", "theta", "n"],
        ["x_next"],
        {"never_inline": True},  # a call node of the SX closed-loop step
    )


def _plant_step(arm, dt: float, integrator: Integrator, capacity: int):
    """Return ``(step, nz, n_extra)``: ``step(x, z, u, tau_d, theta, extra) -> (x_next,
    z_next)``, len(z) and len(extra); ``theta`` the plant's parameters
    (:class:`hedgedyn.plant.PlantStructure`), ``extra`` the number of RK4 substeps
    (``integrator="rk4"``) or nothing (``"idas"``)."""
    n = arm.n_joints
    nx = arm.n_states
    st = arm.structure
    if integrator == "rk4":
        sub = _rk4_substeps(arm, dt, capacity)
        x, u, d = ca.SX.sym("x", nx), ca.SX.sym("u", n), ca.SX.sym("d", n)
        th, count = ca.SX.sym("theta", st.n_parameters), ca.SX.sym("n")
        z = ca.SX.sym("z", 0)
        step = ca.Function("plant_step", [x, z, u, d, th, count], [sub(x, u, d, th, count), z])
        return step, 0, 1
    if integrator == "idas":
        F = arm.integrator(dt, parametric=True)
        xm, zm = ca.MX.sym("x", nx), ca.MX.sym("z", n)
        um, dm = ca.MX.sym("u", n), ca.MX.sym("d", n)
        thm, none = ca.MX.sym("theta", st.n_parameters), ca.MX.sym("extra", 0)
        out = F(x0=xm, z0=zm, p=ca.vertcat(um, dm, thm))
        step = ca.Function("plant_step", [xm, zm, um, dm, thm, none], [out["xf"], out["zf"]])
        return step, n, 0
    raise InputError(f"integrator must be 'rk4' or 'idas', got {integrator!r}")


def _resolve_jit(jit: bool | str, integrator: str) -> bool:
    if jit not in (True, False, "auto"):
        raise InputError(f"jit must be True, False or 'auto', got {jit!r}")
    if integrator == "idas":
        if jit is True:
            raise InputError("jit=True needs integrator='rk4': IDAS cannot be generated to C")
        return False
    if jit == "auto":
        return c_compiler() is not None
    return bool(jit)


#: RK4's stability region reaches -2.785 on the real axis and +-2.828 on the imaginary one;
#: :func:`stable_substeps` keeps :math:`h|\lambda|` below this bound (a 10 % margin).
RK4_STABLE_RADIUS: float = 2.5


def stable_substeps(plant: Any, x0: NDArray[np.float64], dt: float, *, minimum: int = 2) -> int:
    r"""The fewest RK4 steps per sample (at least ``minimum``) with :math:`h|\lambda| \le 2.5`.

    :math:`\lambda` are the eigenvalues of the plant's rate Jacobian
    :math:`\partial f/\partial x` at ``x0`` with zero input (a linear-stability estimate: the
    fastest modes of this plant, friction at rest and the leakage's pressure decay, are set by
    the state, not by the input). For the paper's arm the largest is about 1900 1/s, so
    ``minimum`` (2) steps of 0.5 ms are stable; a thousandfold internal leakage on a motor puts
    one near 5000 1/s, which needs 3.
    """
    n = plant.n_joints
    key = ("stable_substeps", float(dt), int(minimum), np.asarray(x0, dtype=float).tobytes())
    cache: dict[Any, int] = plant.__dict__.setdefault("_stable_substeps", {})
    if key in cache:
        return cache[key]
    st = plant.structure
    jac = st.loops.get("rates_jacobian")
    if jac is None:  # one Jacobian Function per structure, the parameters an input
        x = ca.SX.sym("x", plant.n_states)
        th = ca.SX.sym("theta", st.n_parameters)
        zero = ca.DM.zeros(n)
        jac = ca.Function("rates_jac", [x, th], [ca.jacobian(st.rates(x, zero, zero, th), x)])
        st.loops["rates_jacobian"] = jac
    A = np.asarray(jac(np.asarray(x0, dtype=float), plant.parameter_vector), dtype=float)
    radius = float(np.max(np.abs(np.linalg.eigvals(A)))) if np.all(np.isfinite(A)) else 0.0
    steps = max(int(minimum), int(np.ceil(dt * radius / RK4_STABLE_RADIUS)))
    cache[key] = steps
    return steps


def controller_law(controller: Any) -> DiscreteLaw:
    """The controller's :class:`~hedgedyn.control.DiscreteLaw`, or a clear error.

    Raises
    ------
    hedgedyn.errors.UnsupportedControllerError
        If the controller has no ``discrete_law()`` (the form the compiled engines need).
    """
    make = getattr(controller, "discrete_law", None)
    if make is None:
        raise UnsupportedControllerError(
            f"controller {getattr(controller, 'name', type(controller).__name__)!r} has no "
            "discrete_law() (its CasADi form), which the 'rk4' engine needs; run it with "
            "engine='sampled' or give it a DiscreteLaw (hedgedyn.control.LawController)"
        )
    law = make()
    if not isinstance(law, DiscreteLaw):
        raise UnsupportedControllerError(
            f"discrete_law() must return a hedgedyn.control.DiscreteLaw, got {type(law).__name__}"
        )
    return law


def compiled_loop(
    arm: Any,
    law: DiscreteLaw,
    n_samples: int,
    *,
    dt: float,
    integrator: Integrator = "rk4",
    substeps: int = 2,
    jit: bool | Literal["auto"] = "auto",
    sensor: ca.Function | None = None,
) -> ca.Function:
    """The closed loop over ``n_samples`` samples as one CasADi Function (cached on the arm).

    Signature ``loop(xa0, t, r, dist, m, p) -> (xa, log)``: ``xa0`` the initial augmented
    state (plant state, algebraic guess, controller state), ``t`` (1, K) the sample times,
    ``r`` (3n, K) the reference samples, ``dist`` (n, K) the disturbance torques, ``m``
    (n_m, K) the sensor's inputs (``sensor(q, m) -> q_measured``; none without one), ``p``
    the law's parameters followed by the plant's
    (:attr:`~hedgedyn.plant.HydraulicArm.parameter_vector`: the loop is cached on the plant's
    structure and serves every plant of it) and, for ``integrator="rk4"``, the number of RK4
    substeps per sample (at most :func:`substep_capacity` of ``substeps``: the loop built for
    ``substeps`` serves every count up to that, so a plant that needs another count reuses
    it); ``xa`` (., K) the augmented states after each
    sample and ``log`` (n + n_log, K) the inputs and the law's log at each sample.

    ``jit``: compile the step (controller law + plant sample) to C with
    :func:`hedgedyn._jit.compile_function` (cached on disk by a hash of its source);
    ``"auto"``: for ``integrator="rk4"`` when a C compiler is present. IDAS cannot be
    generated to C, so ``"idas"`` always runs in CasADi's virtual machine (its residual is
    compiled by :class:`hedgedyn.plant.IdasOptions`).
    """
    if int(substeps) < 1:
        raise InputError(f"substeps must be a positive integer, got {substeps!r}")
    if integrator not in ("rk4", "idas"):
        raise InputError(f"integrator must be 'rk4' or 'idas', got {integrator!r}")
    use_jit = _resolve_jit(jit, integrator)
    fn = law.function
    key = (
        "rk4",
        float(dt),
        int(n_samples),
        integrator,
        substep_capacity(substeps) if integrator == "rk4" else 0,
        id(fn),
        use_jit,
        id(sensor),
    )
    # on the plant's structure: every plant of it shares the loop (its parameters are inputs)
    cache: dict[tuple, tuple[ca.Function, Any, Any]] = arm.structure.loops
    if key in cache and cache[key][1] is fn and cache[key][2] is sensor:
        return cache[key][0]
    n = arm.n_joints
    if law.n_u != n:
        raise InputError(f"the controller has {law.n_u} outputs, the plant {n} joints")
    plant_step, nz, n_extra = _plant_step(arm, dt, integrator, substep_capacity(substeps))
    ns, n_p = law.s0.size, law.p.size
    Sym = ca.MX if integrator == "idas" else ca.SX
    nx = arm.n_states
    xa = Sym.sym("xa", nx + nz + ns)
    t, r, d = Sym.sym("t"), Sym.sym("r", 3 * n), Sym.sym("d", n)
    n_m = 0 if sensor is None else sensor.numel_in(1)
    n_theta = arm.structure.n_parameters
    # p: the law's parameters, then the plant's (PlantStructure), then the RK4 substeps
    m, p = Sym.sym("m", n_m), Sym.sym("p", n_p + n_theta + n_extra)
    p_law, theta, extra = p[:n_p], p[n_p : n_p + n_theta], p[n_p + n_theta :]
    x, z, s = xa[:nx], xa[nx : nx + nz], xa[nx + nz :]
    y = arm.structure.outputs(x, theta)
    if sensor is not None:
        y = ca.vertcat(sensor(y[:n], m), y[n:])
    u, s_next, log = fn(s, t, r, y, p_law)
    x_next, z_next = plant_step(x, z, u, d, theta, extra)
    step = ca.Function(
        "closed_loop_step",
        [xa, t, r, d, m, p],
        [ca.vertcat(x_next, z_next, s_next), ca.vertcat(u, log)],
        ["xa", "t", "r", "d", "m", "p"],
        ["xa_next", "log"],
    )
    if use_jit:
        step = compile_function(step)
    loop = _chained_mapaccum(step, int(n_samples))
    if len(cache) >= _MAX_LOOPS:  # the structure lives for the process: keep the newest
        cache.pop(next(iter(cache)))
    cache[key] = (loop, fn, sensor)
    return loop


#: Compiled loops kept per plant structure (the oldest is dropped beyond it).
_MAX_LOOPS = 32


#: Samples per ``mapaccum`` block of :func:`_chained_mapaccum`.
_BLOCK = 1000


def _chained_mapaccum(step: ca.Function, n: int) -> ca.Function:
    """``step.mapaccum(n)`` (accumulating input 0 into output 0) built from blocks.

    CasADi 3.8's ``mapaccum`` takes superlinear time to build in ``n`` (measured 0.02 s for
    1,000 samples, 0.4-0.5 s for 10,001 with the fuzzy PID's step); an MX Function chaining
    ``ceil(n / 1000)`` block calls is the same computation and builds in about 0.04 s. The
    wrapper is kept for a single block too, so that the parameters ``p`` are one column
    whatever ``n`` (a bare ``mapaccum`` would expect one column per sample).
    """
    xa0 = ca.MX.sym("xa0", step.size1_in(0), 1)
    t = ca.MX.sym("t", 1, n)
    r = ca.MX.sym("r", step.size1_in(2), n)
    d = ca.MX.sym("d", step.size1_in(3), n)
    m = ca.MX.sym("m", step.size1_in(4), n)
    p = ca.MX.sym("p", step.size1_in(5), 1)
    blocks: dict[int, ca.Function] = {}
    x, xas, logs = xa0, [], []
    for start in range(0, n, _BLOCK):
        size = min(_BLOCK, n - start)
        if size not in blocks:
            blocks[size] = step.mapaccum(f"closed_loop_{size}", size, [0], [0])
        sl = slice(start, start + size)
        xa, log = blocks[size](x, t[:, sl], r[:, sl], d[:, sl], m[:, sl], p)
        xas.append(xa)
        logs.append(log)
        x = xa[:, size - 1]
    return ca.Function(
        "closed_loop",
        [xa0, t, r, d, m, p],
        [ca.horzcat(*xas), ca.horzcat(*logs)],
        ["xa0", "t", "r", "d", "m", "p"],
        ["xa", "log"],
    )


def simulate_rk4(
    plant: Any,
    controller: Any,
    reference: Callable[..., Any],
    *,
    t_final: float,
    dt: float,
    x0: NDArray[np.float64] | None = None,
    disturbance: Callable[[float], NDArray[np.float64]] | None = None,
    measurement: Any = None,
    integrator: Integrator = "rk4",
    substeps: int | Literal["auto"] = "auto",
    jit: bool | Literal["auto"] = "auto",
    raise_on_failure: bool = True,
    max_steps: int | None = None,
    max_wall_time: float | None = None,
) -> SimulationResult:
    """Simulate the sampled closed loop as compiled CasADi calls.

    Same sampling, zero-order hold and result layout as the ``"sampled"`` engine (the last
    sample's input is computed and logged, not applied). The loop runs in segments of
    :data:`~hedgedyn.simulation.budget.SEGMENT_TIME` (1 s, 1000 samples at 1 ms), one call of
    the compiled loop each, the augmented state carried over; between segments the budgets
    and Ctrl-C are checked (:mod:`~hedgedyn.simulation.budget`).

    Parameters
    ----------
    plant : HydraulicArm
    controller : Controller
        Must provide ``discrete_law()`` (:class:`~hedgedyn.control.DiscreteLaw`).
    reference : callable
        ``reference(t) -> (q, qd, qdd)``, vectorised.
    t_final, dt : float
        Simulated time and sampling period (s).
    x0 : ndarray, shape (n_states,), optional
        Initial state; the plant's equilibrium at the reference's start by default.
    disturbance : callable, optional
        ``disturbance(t) -> tau_d`` (N m), evaluated on the sample grid before the run.
    measurement : sensor model, optional
        A sensor with ``casadi_sensor(t) -> (noise, sensor)`` (e.g.
        :class:`hedgedyn.simulation.signals.SensorModel`): its noise sequence on the grid is
        an input of the compiled loop and ``sensor(q, noise)`` its CasADi form.
    integrator : {"rk4", "idas"}
        How each sample of the plant is integrated (module docstring).
    substeps : int or "auto"
        RK4 steps per sample (``"rk4"`` only). ``"auto"`` (default): the fewest, at least 2,
        that keep every eigenvalue of the plant's Jacobian at the initial state inside RK4's
        stability region with a margin (:func:`stable_substeps`): 2 for the paper's arm; more
        for a stiffer variant (e.g. a thousandfold leakage), which 2 would let blow up.
    jit : bool or "auto"
        Compile the step to C (:func:`compiled_loop`); the first build of a loop compiles
        (about 1-10 s), later builds load the cached library.
    raise_on_failure : bool
        Raise at the first sample that is non-finite or outside the plant's physical domain
        (default); otherwise return the samples up to it with ``success=False``.
    max_steps : int, optional
        RK4 steps of the whole run (``substeps`` per sample; default
        :data:`~hedgedyn.simulation.budget.DEFAULT_STEPS_PER_SAMPLE` per sample). Known before
        each segment: a segment that would exceed it is cut to the samples that fit, and the
        run fails at the first sample that does not. ``integrator="idas"`` takes none (IDAS's
        steps inside the compiled loop are not counted; ``IdasOptions.max_num_steps`` bounds
        each sample).
    max_wall_time : float, optional
        Wall-clock seconds the loop may take (no limit by default), checked after every
        segment.

    Returns
    -------
    SimulationResult
        ``stats`` holds ``engine`` (``"rk4"``), ``integrator``, ``substeps``, ``samples``,
        ``jit``, ``rhs_evals`` (RK4's right-hand-side evaluations), ``rk4_steps`` and
        ``segments`` (the calls of the compiled loop).

    Raises
    ------
    hedgedyn.errors.UnsupportedControllerError
        If the controller has no discrete law.
    hedgedyn.errors.SimulationError
        If a state becomes non-finite, or (:class:`~hedgedyn.errors.PhysicsError`) a pressure
        or a cylinder leaves its physical range (first offending time, joint and value);
        :class:`~hedgedyn.errors.BudgetError` if a budget is used up (the time reached).
    KeyboardInterrupt
        On Ctrl-C, as itself (never as a simulation failure).
    """
    with interruptible() as interrupts:
        return _simulate_rk4(
            plant,
            controller,
            reference,
            interrupts,
            t_final=t_final,
            dt=dt,
            x0=x0,
            disturbance=disturbance,
            measurement=measurement,
            integrator=integrator,
            substeps=substeps,
            jit=jit,
            raise_on_failure=raise_on_failure,
            max_steps=max_steps,
            max_wall_time=max_wall_time,
        )


def _simulate_rk4(
    plant: Any,
    controller: Any,
    reference: Callable[..., Any],
    interrupts: Interrupts,
    *,
    t_final: float,
    dt: float,
    x0: NDArray[np.float64] | None,
    disturbance: Callable[[float], NDArray[np.float64]] | None,
    measurement: Any,
    integrator: Integrator,
    substeps: int | Literal["auto"],
    jit: bool | Literal["auto"],
    raise_on_failure: bool,
    max_steps: int | None,
    max_wall_time: float | None,
) -> SimulationResult:
    law = controller_law(controller)
    grid = prepare_run(plant, controller, reference, t_final=t_final, dt=dt, x0=x0)
    t, x0 = grid.t, grid.x0
    dt = float(dt)
    n = plant.n_joints
    n_steps = t.size - 1
    plant.check_stroke(x0[:n], 0.0)
    dist = disturbance_samples(disturbance, t, n).T
    noise, sensor = np.zeros((0, t.size)), None
    if measurement is not None:
        make = getattr(measurement, "casadi_sensor", None)
        if make is None:
            raise InputError(
                "engine 'rk4' needs a sensor model with a CasADi form (casadi_sensor(t), e.g. "
                "hedgedyn.simulation.signals.SensorModel); a plain callable runs on "
                "engine='sampled'"
            )
        samples, sensor = make(t)
        noise = np.asarray(samples, dtype=float).T
        n_m = sensor.numel_in(1)
        if noise.shape != (n_m, t.size) or not np.all(np.isfinite(noise)):
            raise InputError(
                f"the sensor's samples must be finite of shape ({t.size}, {n_m}), got "
                f"{noise.T.shape}"
            )

    if integrator == "idas" and max_steps is not None:
        raise InputError(
            "engine 'rk4' with integrator='idas' takes no max_steps (IDAS's steps inside the "
            f"compiled loop are not counted), got max_steps={max_steps!r}; use integrator='rk4' "
            "or engine='sampled', or bound IDAS per sample (IdasOptions.max_num_steps)"
        )
    budget = RunBudget.of(max_steps, max_wall_time, n_steps)
    if substeps == "auto":
        substeps = stable_substeps(plant, x0, dt) if integrator == "rk4" else 2
    per_sample = int(substeps) if integrator == "rk4" else 0
    nz = n if integrator == "idas" else 0
    xa = np.concatenate([x0, np.zeros(nz), law.s0])
    # K + 1 controller samples, K plant samples: run K + 1 steps and drop the last state.
    total, segment = n_steps + 1, max(1, round(SEGMENT_TIME / dt))
    xa_parts: list[NDArray[np.float64]] = []
    log_parts: list[NDArray[np.float64]] = []
    failure: SimulationError | None = None
    k0, segments = 0, 0
    # the law's parameters, then the plant's, then (rk4) the substeps per sample
    p_run = np.concatenate(
        [law.p, plant.parameter_vector, [float(per_sample)] if per_sample else []]
    )
    budget.start()
    while k0 < total:
        m = min(segment, total - k0)
        if per_sample:
            # RK4 steps are known before the call: run the samples that fit in the budget
            fits = (budget.max_steps - k0 * per_sample) // per_sample
            m = min(m, fits + (1 if k0 + fits >= n_steps else 0))
            if m <= 0:
                failure = BudgetError(
                    f"step budget used up: sample {k0} would take RK4 step "
                    f"{(k0 + 1) * per_sample:,}, more than max_steps = {budget.max_steps:,}",
                    float(t[max(k0 - 1, 0)]),
                )
                break
        loop = compiled_loop(
            plant,
            law,
            m,
            dt=dt,
            integrator=integrator,
            substeps=substeps,
            jit=jit,
            sensor=sensor,
        )
        sl = slice(k0, k0 + m)
        try:
            with captured_stderr() as err:  # IDAS's diagnostics (integrator="idas")
                xa_t, log_t = evaluate_dense(
                    loop, xa, t[None, sl], grid.r[sl].T, dist[:, sl], noise[:, sl], p_run
                )
        except SolverError as exc:
            interrupts.check()
            msg = str(exc).split(" failed: ", 1)[-1]
            said = idas_diagnostic(err.text)[1]
            msg = f"IDAS: {said} ({msg})" if said else msg
            failure = SimulationError(
                f"in the samples from t = {t[k0]:.6g} s to {t[k0 + m - 1]:.6g} s: {msg}",
                float(t[max(k0 - 1, 0)]),
            )
            failure.__cause__ = exc
            break
        interrupts.check()
        if err.text:
            sys.stderr.write(err.text)  # a successful call's diagnostics are not ours to drop
        xa_parts.append(xa_t)
        log_parts.append(log_t)
        xa = xa_t[-1]
        k0 += m
        segments += 1
        if k0 < total and (why := budget.exceeded(0)) is not None:
            failure = BudgetError(why, float(t[k0 - 1]))
            break
    if not xa_parts:
        assert failure is not None  # the loop ran at least once unless it failed
        raise failure
    xa_t, log_t = np.vstack(xa_parts), np.vstack(log_parts)
    rows = min(k0, t.size)  # samples whose input was computed: t[0 .. rows - 1]
    xs = np.vstack([x0, xa_t[: rows - 1, : plant.n_states]])
    u_all = log_t[:rows, :n]
    keep, success, message = slice(0, rows), failure is None, ""
    fail = first_failure(plant, t[:rows], xs)
    if fail is not None:
        k, err = fail
        if raise_on_failure:
            raise err
        keep, success, message = kept_rows(xs, k), False, str(err)
    elif failure is not None:
        if raise_on_failure:
            raise failure
        message = str(failure)
    parts = unpack_states(plant, xs[keep], u_all[keep])
    return SimulationResult(
        t=t[keep],
        q=parts["q"],
        qd=parts["qd"],
        q_ref=grid.q_ref[keep],
        qd_ref=grid.qd_ref[keep],
        u=u_all[keep],
        x=xs[keep],
        logs=law.unpack_log(log_t[keep, n:]),
        signals={key: val for key, val in parts.items() if key not in ("q", "qd")},
        stats={
            "engine": "rk4",
            "integrator": integrator,
            "substeps": int(substeps) if integrator == "rk4" else None,
            "samples": int(n_steps),
            "jit": _resolve_jit(jit, integrator),
            # explicit-ODE right-hand sides evaluated (4 per RK4 step); IDAS counts its own
            "rhs_evals": 4 * int(substeps) * int(n_steps) if integrator == "rk4" else None,
            "rk4_steps": per_sample * (keep.stop - 1) if integrator == "rk4" else None,
            "segments": segments,
        },
        success=success,
        message=message,
        controller=str(getattr(controller, "name", type(controller).__name__)),
    )
