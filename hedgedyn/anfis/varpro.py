"""Variable projection: the consequents eliminated by least squares, the premises fitted by a
trust-region nonlinear least-squares solver (the default training method of
:func:`hedgedyn.anfis.train`).

For fixed premise parameters :math:`\\theta` the ANFIS output is linear in the consequents,
:math:`o = A(\\theta)\\,c`, so the best consequents are :math:`c(\\theta) = A^+ y` and the
training error depends on the premises alone (Golub and Pereyra, "The differentiation of
pseudo-inverses and nonlinear least squares problems whose variables separate", SIAM J.
Numer. Anal. 10(2), 1973):

.. math::

   r(\\theta) = A(\\theta) A(\\theta)^+ y - y = -P^\\perp(\\theta)\\, y .

Its exact Jacobian, with :math:`A_k = \\partial A/\\partial\\theta_k`, is

.. math::

   \\frac{\\partial r}{\\partial\\theta_k} = P^\\perp A_k c - (A^+)^{\\T} A_k^{\\T} r ,

the first term the output's premise Jacobian at fixed consequents projected off the range of
:math:`A`, the second the consequents' response (Kaufman's simplification drops it; this
module keeps it). :func:`scipy.optimize.least_squares` (``method="trf"``: a trust-region
method whose radius adapts by the ratio of actual to predicted reduction, so there is no step
size to choose) minimises :math:`\\tfrac12\\|r\\|^2` over the premises.

MF validity by reparameterisation, not clipping: the solver works on unconstrained
variables :math:`z`, with widths :math:`\\sigma, a = \\Delta_i e^{z}` (:math:`\\Delta_i` the
span of input :math:`i`'s range), bell exponents :math:`b = e^{z}` and centres
:math:`c = x_{\\min,i} + \\Delta_i z`; every :math:`z` gives a valid network, and the
variables are dimensionless, so the solver behaves the same whatever the inputs' units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hedgedyn.anfis.layers import Structure
from hedgedyn.errors import InputError, NumericalError

__all__ = ["ProjectedProblem", "ProjectionFit", "fit_projection"]


def least_squares(*args: Any, **kwargs: Any) -> Any:
    """:func:`scipy.optimize.least_squares`, imported on first use (``scipy.optimize`` costs
    0.2 s, which ``import hedgedyn`` should not pay for a fit it may never run)."""
    from scipy.optimize import least_squares as solve

    return solve(*args, **kwargs)


#: Solver settings, tried in turn: SciPy's dense trust-region step uses LAPACK ``dgesdd``,
#: which on rare rank-deficient Jacobians fails to converge (seen with redundant premises,
#: e.g. a fuzzy c-means start on inputs the target does not depend on); the run then goes
#: on from the current iterate with column scaling of the Jacobian (another matrix for
#: ``dgesdd``), and last with the SVD-free LSMR subproblem solver.
_SOLVER_SETTINGS: tuple[dict[str, str | float], ...] = (
    {"x_scale": 1.0, "tr_solver": "exact"},
    {"x_scale": "jac", "tr_solver": "exact"},
    {"x_scale": 1.0, "tr_solver": "lsmr"},
)


class _GoalReachedError(Exception):
    """Raised inside the residual to stop the solver once the error goal is met."""


class _NonFiniteJacobianError(Exception):
    """Raised inside the Jacobian when it is not finite: the solver cannot go on."""


@dataclass(frozen=True, slots=True)
class _Evaluation:
    theta: NDArray[np.float64]
    dlog: NDArray[np.float64]
    wbar: NDArray[np.float64]
    Q: NDArray[np.float64]  # orthonormal basis of range(A), (N, rank)
    back: Callable[[NDArray[np.float64]], NDArray[np.float64]]  # M -> (A^+)^T M
    consequents: NDArray[np.float64]  # flat
    output: NDArray[np.float64]
    residual: NDArray[np.float64]
    interpolates: bool = False  # rank N: r = 0 and dr/dz = 0 near this point


def _unused(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """Placeholder of ``back`` where the Jacobian is identically zero (interpolation)."""
    return np.zeros((0, M.shape[1]))


class ProjectedProblem:
    r"""The projected residual :math:`r(z)` of an ANFIS and its exact Jacobian.

    Parameters
    ----------
    structure : Structure
        The network's structure.
    X : ndarray, shape (N, n_inputs)
        Validated training inputs.
    y : ndarray, shape (N,)
        Validated training targets.
    input_ranges : ndarray, shape (n_inputs, 2)
        ``[min, max]`` per input: the origin and scale of the centre and width variables.
    rcond : float, optional
        Relative rank cut-off of :math:`A`'s factorisation (pivoted-QR diagonal entries
        below ``rcond`` times the largest count as zero); default
        ``eps * max(N, n_consequents)`` (NumPy's ``lstsq`` default).

    Notes
    -----
    :math:`A` is factorised by QR with column pivoting (LAPACK ``dgeqp3``),
    :math:`A\Pi = QR`. If it is numerically rank deficient (rank :math:`k`: fewer samples
    than consequents, a constant input, an MF that no sample reaches), the trailing rows of
    :math:`R` are dropped and the QR factorisation :math:`R_{1:k}^{\T} = Q_s R_s` gives the
    minimum-norm consequents and the matching pseudo-inverse (a complete orthogonal
    decomposition, as LAPACK ``dgelsy``). The last evaluation is cached, so
    :meth:`jacobian` at the point :meth:`residual` just evaluated costs no second forward
    pass.
    """

    def __init__(
        self,
        structure: Structure,
        X: NDArray[np.float64],
        y: NDArray[np.float64],
        input_ranges: NDArray[np.float64],
        *,
        rcond: float | None = None,
    ) -> None:
        self.structure = structure
        self.X = X
        self.y = y
        rng = np.asarray(input_ranges, dtype=np.float64)
        if rng.shape != (structure.n_inputs, 2) or np.any(rng[:, 1] <= rng[:, 0]):
            raise InputError(f"input_ranges must be (n_inputs, 2) with min < max, got {rng}")
        inp = structure.parameter_input
        role = structure.parameter_role
        self._lo = rng[inp, 0]
        self._span = rng[inp, 1] - rng[inp, 0]
        self._centre = role == 2
        self._bell_b = role == 1
        self._width = role == 0
        n_c = structure.n_rules * structure.consequent_shape[1]
        self._cut = (
            float(rcond) if rcond is not None else np.finfo(float).eps * max(X.shape[0], n_c)
        )
        self._last: tuple[bytes, _Evaluation] | None = None

    # ------------------------------------------------------------------ variables

    def to_variables(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """Premise vector -> unconstrained variables ``z`` (a width's sign is dropped: the
        MFs depend on ``|sigma|`` and ``|a|`` only)."""
        z = np.empty_like(theta, dtype=np.float64)
        w, b, c = self._width, self._bell_b, self._centre
        z[w] = np.log(np.abs(theta[w]) / self._span[w])
        z[b] = np.log(theta[b])
        z[c] = (theta[c] - self._lo[c]) / self._span[c]
        return z

    def to_premises(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unconstrained variables -> premise vector (always valid: widths, b > 0)."""
        theta = np.empty_like(z)
        w, b, c = self._width, self._bell_b, self._centre
        theta[w] = self._span[w] * np.exp(z[w])
        theta[b] = np.exp(z[b])
        theta[c] = self._lo[c] + self._span[c] * z[c]
        return theta

    def bounds(self, z0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bounds of the variables: a width (``sigma``, ``a``) at most the input's span.

        An MF wider than its universe is nearly constant on the data; its rules' columns of
        :math:`A` then nearly repeat the others, the least-squares consequents grow into
        large numbers that cancel, and the network swings between the training points. The
        bound keeps every MF a partition of its input. A start wider than that keeps its
        own width as the bound (the start is never moved).
        """
        lb = np.full(z0.shape, -np.inf)
        ub = np.full(z0.shape, np.inf)
        ub[self._width] = np.maximum(0.0, z0[self._width])
        return lb, ub

    # ------------------------------------------------------------------ evaluation

    def evaluate(self, z: NDArray[np.float64]) -> _Evaluation:
        """Forward pass, factorisation of A, least-squares consequents and residual at ``z``."""
        from scipy.linalg import qr, solve_triangular  # here: ``import hedgedyn`` stays fast

        key = z.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        s = self.structure
        theta = self.to_premises(z)
        logmu, dlog = s.log_membership_derivatives(self.X, theta)
        wbar = s.normalized_strengths(logmu)
        A = s.design_matrix(self.X, wbar)
        N = A.shape[0]
        if A.shape[1] > N:  # more consequents than samples: try A^T = Q_t R_t (one QR)
            Qt, Rt = np.linalg.qr(A.T)
            d = np.abs(np.diag(Rt))
            if d.size and d.min() > self._cut * d.max():  # full row rank: A interpolates
                cons = Qt @ solve_triangular(Rt, self.y, trans="T", check_finite=False)
                ev = _Evaluation(
                    theta,
                    dlog,
                    wbar,
                    np.empty((N, 0)),
                    _unused,
                    cons,
                    self.y.copy(),
                    np.zeros(N),
                    interpolates=True,
                )
                self._last = (key, ev)
                return ev
        Qf, R, piv = qr(A, mode="economic", pivoting=True, check_finite=False)
        d = np.abs(np.diag(R))
        r = int(np.sum(d > self._cut * d[0])) if d.size and d[0] > 0 else 0
        Q = Qf[:, :r]
        qy = Q.T @ self.y
        cons = np.zeros(A.shape[1])
        if r == A.shape[1]:  # full column rank: A P = Q R
            cons[piv] = solve_triangular(R, qy, check_finite=False)

            def back(M: NDArray[np.float64]) -> NDArray[np.float64]:
                return Q @ solve_triangular(R, M[piv], trans="T", check_finite=False)

        else:  # rank r: A P ~ Q_r S, S = R[:r]; S^T = Qs Rs gives the minimum-norm solution
            Qs, Rs = np.linalg.qr(R[:r].T)
            cons[piv] = Qs @ solve_triangular(Rs, qy, trans="T", check_finite=False)

            def back(M: NDArray[np.float64]) -> NDArray[np.float64]:
                return Q @ solve_triangular(Rs, Qs.T @ M[piv], check_finite=False)

        # rank N: A interpolates, the projection is the identity
        out = self.y.copy() if r == self.X.shape[0] else Q @ qy
        ev = _Evaluation(theta, dlog, wbar, Q, back, cons, out, out - self.y)
        self._last = (key, ev)
        return ev

    def residual(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """:math:`r(z) = A c(z) - y`, shape (N,)."""
        return self.evaluate(z).residual

    def jacobian(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exact :math:`\\partial r/\\partial z`, shape (N, n_premise) (Golub-Pereyra)."""
        ev = self.evaluate(z)
        if ev.interpolates or ev.Q.shape[1] == self.X.shape[0]:  # r = 0 for every nearby z
            return np.zeros((self.X.shape[0], z.size))
        s = self.structure
        f = s.rule_outputs(self.X, ev.consequents.reshape(s.consequent_shape))
        Jo = s.output_jacobian(ev.dlog, ev.wbar, f, ev.output)
        M = s.design_jacobian_transpose(self.X, ev.dlog, ev.wbar, ev.residual)
        J = Jo - ev.Q @ (ev.Q.T @ Jo) - ev.back(M)
        dtheta_dz = np.where(self._centre, self._span, ev.theta)
        return J * dtheta_dz


class _Tracker:
    """Per-evaluation record; the current iterate is the lowest training cost so far (the
    trust-region method accepts a trial point only if it lowers the cost)."""

    def __init__(self, z0: NDArray[np.float64]) -> None:
        self.current = z0.copy()
        self.current_rmse = np.inf
        self.kept = z0.copy()
        self.kept_crit = np.inf
        self.kept_index = -1
        self.rmse: list[float] = []
        self.vrmse: list[float] = []
        self.steps: list[float] = []
        self.restarted = False

    def record(self, z: NDArray[np.float64], rmse: float, vrmse: float | None) -> None:
        self.steps.append(float(np.linalg.norm(z - self.current)))
        self.rmse.append(rmse)
        crit = rmse
        if vrmse is not None:
            self.vrmse.append(vrmse)
            crit = vrmse
        if crit < self.kept_crit:
            self.kept, self.kept_crit, self.kept_index = z.copy(), crit, len(self.rmse) - 1
        if rmse < self.current_rmse:
            self.current, self.current_rmse = z.copy(), rmse


@dataclass(frozen=True, slots=True)
class ProjectionFit:
    """Result of :func:`fit_projection`: one entry per evaluation of the projected problem."""

    premises: NDArray[np.float64]
    """Premise vector of the best evaluation."""
    consequents: NDArray[np.float64]
    """Its least-squares consequents, shape ``structure.consequent_shape``."""
    train_rmse: NDArray[np.float64]
    """Training RMSE of every evaluated premise vector (trial points included)."""
    validation_rmse: NDArray[np.float64] | None
    """Validation RMSE of every evaluated premise vector (None without validation data)."""
    step_size: NDArray[np.float64]
    """Length, in the variables ``z``, of the trial step that produced each evaluation (0 for
    the start)."""
    best_epoch: int
    """Index of the kept evaluation -- lowest validation RMSE, else lowest training RMSE."""
    stopped_by: str
    """``"converged"`` (SciPy's ftol/xtol/gtol test), ``"epochs"`` (evaluation budget),
    ``"error_goal"``, or ``"solver_failure"`` (every solver setting failed; the best point
    so far is kept)."""
    message: str
    """SciPy's termination message."""


def fit_projection(
    structure: Structure,
    X: NDArray[np.float64],
    y: NDArray[np.float64],
    theta0: NDArray[np.float64],
    input_ranges: NDArray[np.float64],
    *,
    max_evaluations: int,
    validation: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    error_goal: float = 0.0,
    tolerance: float = 1e-8,
    rcond: float | None = None,
    on_evaluation: Callable[[float], None] | None = None,
) -> ProjectionFit:
    """Fit the premises by variable projection and a trust-region solver.

    Parameters
    ----------
    structure : Structure
    X, y : ndarray
        Validated training data, shapes (N, n_inputs) and (N,).
    theta0 : ndarray, shape (n_premise,)
        Starting premise vector (valid MF parameters).
    input_ranges : ndarray, shape (n_inputs, 2)
        Scales of the variables (:class:`ProjectedProblem`).
    max_evaluations : int
        Budget of residual evaluations (SciPy's ``max_nfev``); each one is a forward pass
        and a least-squares solve, the cost of one hybrid epoch's first half.
    validation : (X_val, y_val), optional
        Validated checking data: the evaluation with the lowest validation RMSE is kept.
    error_goal : float
        Stop as soon as an evaluation's training RMSE is <= this.
    tolerance : float
        SciPy's ``ftol``, ``xtol`` and ``gtol``: relative change of the cost, relative step
        in ``z``, and largest gradient component of the cost
        :math:`\\tfrac12 (\\mathrm{RMSE}/\\operatorname{std} y)^2` w.r.t. ``z``
        (dimensionless, so the same for any units of inputs and output).
    rcond : float, optional
        Rank cut-off (:class:`ProjectedProblem`).
    on_evaluation : callable, optional
        Called with each evaluation's training RMSE (progress reporting).

    Returns
    -------
    ProjectionFit

    Raises
    ------
    hedgedyn.errors.NumericalError
        The residual is not finite at the start.
    """
    problem = ProjectedProblem(structure, X, y, input_ranges, rcond=rcond)
    n = X.shape[0]
    track = _Tracker(problem.to_variables(theta0))
    # The solver sees r / (sqrt(N) std(y)): its cost is half the squared relative RMSE, so
    # the tolerances (gtol is absolute in SciPy) mean the same for any output units.
    sd = float(np.std(y))
    weight = 1.0 / (np.sqrt(n) * (sd if sd > 0 else 1.0))

    def fun(z: NDArray[np.float64]) -> NDArray[np.float64]:
        # A trial point far out may overflow; the non-finite result is handled below (the
        # trust region shrinks), so numpy's warnings would only alarm.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            ev = problem.evaluate(z)
        r = ev.residual
        if track.restarted and np.array_equal(z, track.current):
            track.restarted = False  # a restart's first call: already recorded
            return r * weight
        e = float(np.sqrt(r @ r / n))
        if not np.isfinite(e):
            if not track.rmse:
                raise NumericalError("the training error is not finite at the initial premises")
            return np.full(n, np.inf)  # the trust region shrinks and tries again
        crit = e
        if validation is not None:
            Xv, yv = validation
            ov = structure.forward(
                Xv, ev.theta, ev.consequents.reshape(structure.consequent_shape)
            )
            crit = float(np.sqrt(np.mean((ov - yv) ** 2)))
        track.record(z, e, crit if validation is not None else None)
        if on_evaluation is not None:
            on_evaluation(e)
        if e <= error_goal:
            raise _GoalReachedError
        return r * weight

    def jac(z: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            J = problem.jacobian(z) * weight
        if not np.all(np.isfinite(J)):
            raise _NonFiniteJacobianError(
                f"the Jacobian overflowed after {len(track.rmse)} evaluations (inputs or "
                "targets of extreme magnitude? scale the data)"
            )
        return J

    lower, upper = problem.bounds(track.current)
    stopped_by, notes = "epochs", []
    for settings in _SOLVER_SETTINGS:
        budget = int(max_evaluations) - len(track.rmse) + (1 if track.rmse else 0)
        if budget < 2 and track.rmse:
            break
        track.restarted = bool(track.rmse)
        try:
            res = least_squares(
                fun,
                track.current,
                jac=jac,
                method="trf",
                bounds=(lower, upper),
                ftol=tolerance,
                xtol=tolerance,
                gtol=tolerance,
                max_nfev=budget,
                **settings,  # type: ignore[arg-type]
            )
        except _GoalReachedError:
            stopped_by = "error_goal"
            notes.append(f"training RMSE <= error_goal = {error_goal:g}")
            break
        except _NonFiniteJacobianError as exc:
            stopped_by = "solver_failure"
            notes.append(str(exc))
            break
        except np.linalg.LinAlgError as exc:
            notes.append(
                f"the trust-region step with {settings} failed after {len(track.rmse)} "
                f"evaluations ({exc}); continued from the current iterate"
            )
            continue
        stopped_by = "epochs" if res.status == 0 else "converged"
        notes.append(str(res.message))
        break
    else:
        stopped_by = "solver_failure"
    message = "; ".join(notes)
    ev = problem.evaluate(track.kept)
    return ProjectionFit(
        premises=ev.theta.copy(),
        consequents=ev.consequents.reshape(structure.consequent_shape).copy(),
        train_rmse=np.array(track.rmse),
        validation_rmse=None if validation is None else np.array(track.vrmse),
        step_size=np.array(track.steps),
        best_epoch=track.kept_index,
        stopped_by=stopped_by,
        message=message,
    )
