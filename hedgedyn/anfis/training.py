"""Training an :class:`~hedgedyn.anfis.Anfis`: variable projection (default), Jang's hybrid
rule, plain backpropagation.

``method="varpro"`` (default; :mod:`hedgedyn.anfis.varpro`): the consequents are eliminated by
least squares and the premises fitted by SciPy's trust-region least-squares solver with the
exact Jacobian of the projected residual; no step size to choose, MF validity by
reparameterisation.

``method="hybrid"`` (Jang 1993; MATLAB ``anfis`` with ``OptimizationMethod=1``), one epoch:

1. forward pass to layer 3 with the premise parameters fixed; the output is linear in the
   consequent parameters, :math:`o = A(\\text{premise})\\,\\theta`, so they are set to the
   least-squares solution (:func:`hedgedyn.anfis.lse.solve_consequents`);
2. the epoch's training (and validation) RMSE is measured with these parameters, and the
   parameters are kept if they are the best so far;
3. backward pass: the gradient :math:`g` of :math:`E = \\sum_n (o_n - y_n)^2` w.r.t. the
   premise parameters, back through layers 5..1, and the step
   :math:`\\Delta = -\\kappa\\,g / \\|g\\|_2` (the step size :math:`\\kappa` is the length of
   the update, as in MATLAB);
4. Jang's step-size rule (:func:`update_step_size`).

``method="backprop"`` (MATLAB's ``OptimizationMethod=0``) measures the error and takes the
same normalised step on all parameters, premises and consequents.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._native import interrupts_as_themselves
from hedgedyn.anfis.arrays import as_finite_matrix, as_finite_vector
from hedgedyn.anfis.lse import ParametrisedNetwork, solve_consequents
from hedgedyn.anfis.varpro import fit_projection
from hedgedyn.errors import InputError, InputTypeError, NumericalError

__all__ = [
    "MATLAB_EPOCHS",
    "METHODS",
    "VARPRO_EPOCHS",
    "TrainingHistory",
    "squared_error_gradient",
    "train",
    "update_step_size",
]

#: Training methods of :func:`train`; the first is the default.
METHODS = ("varpro", "hybrid", "backprop")

#: Epochs of the hybrid and backprop methods when none are given (MATLAB ``anfis``).
MATLAB_EPOCHS = 10

#: Evaluation budget of the varpro method when no ``epochs`` are given: it stops earlier
#: when SciPy's convergence test holds (Jang's Example 1: 33 evaluations, Example 2: 122).
#: Assumed: the cost of 1000 hybrid epochs' forward passes; an over-parameterised fit on
#: noisy data can creep on for thousands of evaluations with no gain on checking data.
VARPRO_EPOCHS = 1000


@dataclass(frozen=True, slots=True)
class TrainingHistory:
    """Per-epoch record of a :func:`train` run.

    An *epoch* is one pass over the training data with one set of premise parameters and
    their least-squares consequents: for ``"hybrid"`` one epoch of Jang's rule; for
    ``"varpro"`` one evaluation of the projected residual (trial points of the trust region
    included); for ``"backprop"`` one gradient epoch.

    Attributes
    ----------
    train_rmse : ndarray, shape (n_epochs,)
        Training RMSE of epoch k (hybrid: after its least-squares step and before its
        gradient step, MATLAB's ``trainError``), in the output's units.
    validation_rmse : ndarray, shape (n_epochs,) or None
        RMSE on the validation data with the same parameters (MATLAB's ``chkError``).
    step_size : ndarray, shape (n_epochs,)
        Hybrid/backprop: the step size (length of the parameter update) used by epoch k's
        gradient step. Varpro: the length, in the solver's dimensionless variables, of the
        trial step that produced epoch k (0 for the start).
    best_epoch : int
        0-based epoch whose parameters the network holds on return: minimum validation
        RMSE, or minimum training RMSE without validation data (first one on ties).
    method : str
        ``"varpro"``, ``"hybrid"`` or ``"backprop"``.
    stopped_by : str
        ``"epochs"`` (budget used up), ``"error_goal"`` (training RMSE <= ``error_goal``) or,
        for varpro, ``"converged"`` (SciPy's tolerance test).
    message : str
        How the run ended, in words (for varpro SciPy's message).
    """

    train_rmse: NDArray[np.float64]
    validation_rmse: NDArray[np.float64] | None
    step_size: NDArray[np.float64]
    best_epoch: int
    method: str
    stopped_by: str
    message: str = ""

    @property
    def n_epochs(self) -> int:
        """Number of epochs run."""
        return int(self.train_rmse.size)

    @property
    def best_train_rmse(self) -> float:
        """Training RMSE of :attr:`best_epoch`."""
        return float(self.train_rmse[self.best_epoch])

    @property
    def best_validation_rmse(self) -> float | None:
        """Validation RMSE of :attr:`best_epoch` (None without validation data)."""
        if self.validation_rmse is None:
            return None
        return float(self.validation_rmse[self.best_epoch])


def update_step_size(
    errors: NDArray[np.float64] | list[float],
    epoch: int,
    step: float,
    last_decrease: int,
    last_increase: int,
    *,
    increase: float = 1.1,
    decrease: float = 0.9,
) -> tuple[float, int, int]:
    """Jang's heuristic step-size rule after epoch ``epoch``, as MATLAB's ``anfis`` applies it.

    Rule 2 (checked first): two consecutive combinations of one increase and one reduction,
    ``e[k-4] < e[k-3] > e[k-2] < e[k-1] > e[k]``, multiply the step by ``decrease``. Rule 1:
    four consecutive reductions, ``e[k] < e[k-1] < ... < e[k-4]``, multiply it by
    ``increase``. Each rule is checked only once four epochs have passed since *its own* last
    firing (``epoch - last_decrease >= 4``, ``epoch - last_increase >= 4``; both start at
    0), and a rate of exactly 1 disables its rule (MathWorks ``learning.c`` /
    ``anfisUpdateStepSize``, Fuzzy Logic Toolbox 2002, keeps ``last_dec_ss`` and
    ``last_inc_ss`` apart; Jang 1993 states the two rules).

    Parameters
    ----------
    errors : array_like
        Error measure per epoch; entries ``0..epoch`` are used.
    epoch : int
        Current epoch (0-based).
    step : float
        Current step size.
    last_decrease, last_increase : int
        Epochs of the last decrease and increase (0 before any).
    increase, decrease : float
        MATLAB's defaults ``StepSizeIncreaseRate = 1.1``, ``StepSizeDecreaseRate = 0.9``.

    Returns
    -------
    (float, int, int)
        The new step size, ``last_decrease`` and ``last_increase``.
    """
    k, e = epoch, errors
    if (
        decrease != 1.0
        and k - last_decrease >= 4
        and e[k] < e[k - 1]
        and e[k - 1] > e[k - 2]
        and e[k - 2] < e[k - 3]
        and e[k - 3] > e[k - 4]
    ):
        return step * decrease, k, last_increase
    if (
        increase != 1.0
        and k - last_increase >= 4
        and e[k] < e[k - 1] < e[k - 2] < e[k - 3] < e[k - 4]
    ):
        return step * increase, last_decrease, k
    return step, last_decrease, last_increase


def squared_error_gradient(
    net: ParametrisedNetwork, X: ArrayLike, y: ArrayLike
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Sum of squared errors :math:`E` and its gradients w.r.t. premises and consequents.

    Parameters
    ----------
    net : Anfis
    X : array_like, shape (N, n_inputs)
    y : array_like, shape (N,)

    Returns
    -------
    E : float
    g_premise : ndarray, shape (n_premise,)
        In the order of :attr:`Anfis.premise_vector`.
    g_consequent : ndarray, shape of ``net.consequents``
    """
    s = net.structure
    Xa = as_finite_matrix(X, s.n_inputs, "X")
    ya = as_finite_vector(y, Xa.shape[0], "y")
    cons = net.consequents
    logmu, dlog = s.log_membership_derivatives(Xa, net.premise_vector)
    wbar = s.normalized_strengths(logmu)
    f = s.rule_outputs(Xa, cons)
    out = np.einsum("nr,nr->n", wbar, f)
    e = out - ya
    dE_do = 2.0 * e
    g_prem = s.premise_gradient(dlog, wbar, f, out, dE_do)
    g_cons = (s.design_matrix(Xa, wbar).T @ dE_do).reshape(cons.shape)
    return float(e @ e), g_prem, g_cons


def _check_options(
    method: str,
    epochs: int | None,
    initial_step: float,
    step_increase: float,
    step_decrease: float,
    error_goal: float,
    tolerance: float,
) -> None:
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if epochs is not None and (
        isinstance(epochs, bool) or not isinstance(epochs, (int, np.integer)) or epochs < 1
    ):
        raise InputError(f"epochs must be a positive integer or None, got {epochs!r}")
    for name, v in (
        ("initial_step", initial_step),
        ("step_increase", step_increase),
        ("step_decrease", step_decrease),
        ("tolerance", tolerance),
    ):
        if not (isinstance(v, (int, float, np.floating, np.integer)) and np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive finite number, got {v!r}")
    if not (
        isinstance(error_goal, (int, float, np.floating, np.integer))
        and np.isfinite(error_goal)
        and error_goal >= 0
    ):
        raise InputError(f"error_goal must be a finite number >= 0, got {error_goal!r}")


@interrupts_as_themselves
def train(
    net: ParametrisedNetwork,
    X: ArrayLike,
    y: ArrayLike,
    *,
    epochs: int | None = None,
    validation: tuple[ArrayLike, ArrayLike] | None = None,
    method: str = "varpro",
    initial_step: float = 0.01,
    step_increase: float = 1.1,
    step_decrease: float = 0.9,
    error_goal: float = 0.0,
    tolerance: float = 1e-8,
    rcond: float | None = None,
    progress: bool = False,
) -> TrainingHistory:
    """Train ``net`` in place; it ends with the parameters of the best epoch.

    Parameters
    ----------
    net : Anfis
        Network to train (its current parameters are the starting point).
    X : array_like, shape (N, n_inputs)
        Training inputs (finite).
    y : array_like, shape (N,)
        Training targets (finite).
    epochs : int, optional
        Maximum number of epochs (:class:`TrainingHistory` says what one is). Default: for
        ``"hybrid"``/``"backprop"`` 10 (MATLAB's ``EpochNumber``); for ``"varpro"`` run until
        SciPy's convergence test holds, at most :data:`VARPRO_EPOCHS` = 1000 evaluations.
    validation : (X_val, y_val), optional
        Checking data (MATLAB ``ValidationData``): the parameters of the epoch with the
        lowest validation RMSE are kept.
    method : {"varpro", "hybrid", "backprop"}
        ``"varpro"``: variable projection with a trust-region solver
        (:mod:`hedgedyn.anfis.varpro`). ``"hybrid"``: Jang's least squares for the
        consequents + normalised gradient steps for the premises (MATLAB-compatible).
        ``"backprop"``: normalised gradient steps for all parameters.
    initial_step : float
        Hybrid/backprop: initial step size, the length of the first parameter update in
        parameter space (MATLAB ``InitialStepSize`` = 0.01). Varpro has no step size: its
        trust region starts at the size of the starting point and adapts by the ratio of
        actual to predicted reduction; the value is checked but does not act.
    step_increase, step_decrease : float
        Hybrid/backprop: the factors of Jang's rule (MATLAB 1.1 and 0.9); 1 disables a rule.
        Checked, not used, by varpro.
    error_goal : float
        Stop once the training RMSE is <= this (MATLAB ``ErrorGoal`` = 0).
    tolerance : float
        Varpro: SciPy's ``ftol = xtol = gtol`` (default 1e-8, SciPy's). Checked, not used,
        by the gradient methods.
    rcond : float, optional
        Cut-off for small singular values in the least-squares step.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    TrainingHistory

    Raises
    ------
    hedgedyn.errors.InputError
        Bad shapes, non-finite data or options.
    hedgedyn.errors.InputTypeError
        ``validation`` is not a pair; an unknown keyword (a ``TypeError`` from Python).
    hedgedyn.errors.NumericalError
        A least-squares step failed, a parameter or the varpro Jacobian became non-finite,
        or every varpro solver setting failed (not expected for finite data of moderate
        magnitude; the network then keeps its best parameters so far).
    """
    _check_options(
        method, epochs, initial_step, step_increase, step_decrease, error_goal, tolerance
    )
    s = net.structure
    Xt = as_finite_matrix(X, s.n_inputs, "X")
    yt = as_finite_vector(y, Xt.shape[0], "y")
    val = None
    if validation is not None:
        if not (isinstance(validation, (tuple, list)) and len(validation) == 2):
            raise InputTypeError("validation must be a pair (X_val, y_val)")
        Xv = as_finite_matrix(validation[0], s.n_inputs, "validation X")
        val = (Xv, as_finite_vector(validation[1], Xv.shape[0], "validation y"))
    lo, hi = float(yt.min()), float(yt.max())
    output_range = (lo, hi) if lo < hi else None

    if epochs is None:
        epochs = VARPRO_EPOCHS if method == "varpro" else MATLAB_EPOCHS
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=int(epochs), desc=f"ANFIS ({method})", unit="epoch")
    try:
        if method == "varpro":
            history = _train_varpro(
                net, Xt, yt, val, int(epochs), error_goal, tolerance, rcond, bar, output_range
            )
        else:
            history = _train_gradient(
                net,
                Xt,
                yt,
                val,
                int(epochs),
                method == "hybrid",
                float(initial_step),
                float(step_increase),
                float(step_decrease),
                error_goal,
                rcond,
                bar,
                output_range,
            )
    finally:
        if bar is not None:
            bar.close()
    return history


def _train_varpro(
    net: ParametrisedNetwork,
    Xt: NDArray[np.float64],
    yt: NDArray[np.float64],
    val: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    epochs: int,
    error_goal: float,
    tolerance: float,
    rcond: float | None,
    bar: object,
    output_range: tuple[float, float] | None,
) -> TrainingHistory:
    s = net.structure

    def tick(rmse: float) -> None:
        if bar is not None:
            bar.update(1)  # type: ignore[attr-defined]
            bar.set_postfix(rmse=f"{rmse:.4g}")  # type: ignore[attr-defined]

    fit = fit_projection(
        s,
        Xt,
        yt,
        net.premise_vector,
        net.input_ranges,
        max_evaluations=epochs,
        validation=val,
        error_goal=error_goal,
        tolerance=tolerance,
        rcond=rcond,
        on_evaluation=tick,
    )
    net.set_parameters(fit.premises, fit.consequents, output_range=output_range)
    if fit.stopped_by == "solver_failure":
        raise NumericalError(
            f"training stopped after {fit.train_rmse.size} evaluations: {fit.message}; the "
            "network holds the best parameters so far"
        )
    return TrainingHistory(
        train_rmse=fit.train_rmse,
        validation_rmse=fit.validation_rmse,
        step_size=fit.step_size,
        best_epoch=fit.best_epoch,
        method="varpro",
        stopped_by=fit.stopped_by,
        message=fit.message,
    )


def _train_gradient(
    net: ParametrisedNetwork,
    Xt: NDArray[np.float64],
    yt: NDArray[np.float64],
    val: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    epochs: int,
    hybrid: bool,
    initial_step: float,
    step_increase: float,
    step_decrease: float,
    error_goal: float,
    rcond: float | None,
    bar: object,
    output_range: tuple[float, float] | None,
) -> TrainingHistory:
    """Jang's hybrid rule (``hybrid=True``) or backpropagation, as MATLAB's ``learning.c``."""
    s = net.structure
    n = Xt.shape[0]
    theta = net.premise_vector
    cons = net.consequents
    cons_shape = cons.shape
    train_rmse = np.empty(epochs)
    val_rmse = np.empty(epochs) if val is not None else None
    steps = np.empty(epochs)
    step, last_dec, last_inc = initial_step, 0, 0
    best_err, best_epoch = np.inf, -1
    best_theta, best_cons = theta.copy(), cons.copy()
    stopped_by = "epochs"
    k = -1
    try:
        for k in range(epochs):
            # Forward pass, layers 1-3 (premises fixed).
            logmu, dlog = s.log_membership_derivatives(Xt, theta)
            wbar = s.normalized_strengths(logmu)
            if hybrid:
                cons = solve_consequents(s, Xt, wbar, yt, rcond=rcond).reshape(cons_shape)
            f = s.rule_outputs(Xt, cons)
            out = np.einsum("nr,nr->n", wbar, f)
            e = out - yt
            train_rmse[k] = np.sqrt((e @ e) / n)
            if not np.isfinite(train_rmse[k]):
                raise NumericalError(f"training error became non-finite at epoch {k}")
            if val_rmse is not None and val is not None:
                ev = s.forward(val[0], theta, cons) - val[1]
                val_rmse[k] = np.sqrt((ev @ ev) / ev.size)
                crit = val_rmse[k]
            else:
                crit = train_rmse[k]
            if crit < best_err:
                best_err, best_epoch = crit, k
                best_theta, best_cons = theta.copy(), cons.copy()
            if bar is not None:
                bar.update(1)  # type: ignore[attr-defined]
                bar.set_postfix(rmse=f"{train_rmse[k]:.4g}", step=f"{step:.3g}")  # type: ignore[attr-defined]
            steps[k] = step
            if train_rmse[k] <= error_goal:
                stopped_by = "error_goal"
                break
            # Backward pass and normalised gradient step.
            dE_do = 2.0 * e
            g = s.premise_gradient(dlog, wbar, f, out, dE_do)
            if hybrid:
                norm = np.sqrt(g @ g)
                if norm > 0.0:
                    theta = theta - (step / norm) * g
            else:
                gc = s.design_matrix(Xt, wbar).T @ dE_do
                norm = np.sqrt(g @ g + gc @ gc)
                if norm > 0.0:
                    theta = theta - (step / norm) * g
                    cons = cons - (step / norm) * gc.reshape(cons_shape)
            if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(cons))):
                raise NumericalError(f"ANFIS parameters became non-finite at epoch {k}")
            step, last_dec, last_inc = update_step_size(
                train_rmse,
                k,
                step,
                last_dec,
                last_inc,
                increase=step_increase,
                decrease=step_decrease,
            )
    finally:
        n_run = k + 1
        if best_epoch >= 0:
            net.set_parameters(best_theta, best_cons, output_range=output_range)
    return TrainingHistory(
        train_rmse=train_rmse[:n_run].copy(),
        validation_rmse=None if val_rmse is None else val_rmse[:n_run].copy(),
        step_size=steps[:n_run].copy(),
        best_epoch=int(best_epoch),
        method="hybrid" if hybrid else "backprop",
        stopped_by=stopped_by,
        message=f"stopped by {stopped_by} after {n_run} epochs",
    )
