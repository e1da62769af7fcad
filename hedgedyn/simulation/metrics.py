"""Tracking-error metrics of the paper's Table 1 and its text.

The seed paper's Table 1 reports, per joint, the mean absolute error (MAE) and the root mean
square error (RMSE) of the angular tracking error over the 10 s run, in rad. Its section 5 also
describes overshoot and the time at which "each link tracks the expected trajectory" (about 2.1,
2.5, 2.2 and 2.0 s under PID); :func:`tracking_time` makes that notion precise: the first time
after which the error stays inside a band for the rest of the run.

All functions take arrays with time along the first axis, shape ``(N,)`` or ``(N, n_joints)``,
and return one value per joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._checks import float_array
from hedgedyn.errors import InputError

__all__ = [
    "ERROR_METRICS",
    "MetricError",
    "TrackingMetrics",
    "mae",
    "max_abs_error",
    "metric_error",
    "overshoot",
    "rmse",
    "tracking_metrics",
    "tracking_time",
]


def _errors(q: ArrayLike, q_ref: ArrayLike) -> NDArray[np.float64]:
    q_arr = float_array(q, "q", finite=False)
    r_arr = float_array(q_ref, "q_ref", finite=False)
    if q_arr.shape != r_arr.shape:
        raise InputError(
            f"q has shape {q_arr.shape} but q_ref has shape {r_arr.shape}; expected equal shapes"
        )
    if q_arr.ndim not in (1, 2) or q_arr.shape[0] == 0:
        raise InputError(f"expected a non-empty (N,) or (N, n_joints) array, got {q_arr.shape}")
    e = r_arr - q_arr
    if not np.all(np.isfinite(e)):
        bad = np.argwhere(~np.isfinite(e))[0]
        raise InputError(f"tracking error is not finite at index {tuple(int(i) for i in bad)}")
    return e


def mae(q: ArrayLike, q_ref: ArrayLike) -> NDArray[np.float64] | float:
    """Mean absolute error, ``mean(|q_ref - q|)`` over time (Table 1, rad).

    Parameters
    ----------
    q, q_ref : array_like, shape (N,) or (N, n_joints)
        Measured and reference trajectories sampled at the same times.

    Returns
    -------
    float or ndarray, shape (n_joints,)
    """
    return np.mean(np.abs(_errors(q, q_ref)), axis=0)


def rmse(q: ArrayLike, q_ref: ArrayLike) -> NDArray[np.float64] | float:
    """Root mean square error, ``sqrt(mean((q_ref - q)**2))`` over time (Table 1, rad)."""
    return np.sqrt(np.mean(_errors(q, q_ref) ** 2, axis=0))


def max_abs_error(q: ArrayLike, q_ref: ArrayLike) -> NDArray[np.float64] | float:
    """Largest absolute tracking error over the run."""
    return np.max(np.abs(_errors(q, q_ref)), axis=0)


def overshoot(q: ArrayLike, q_ref: ArrayLike) -> NDArray[np.float64] | float:
    """Overshoot beyond the reference's final value, in the direction of travel.

    For a joint whose reference moves from ``q_ref[0]`` to ``q_ref[-1]``, the overshoot is
    ``max(0, max_t s (q(t) - q_ref[-1]))`` with ``s = sign(q_ref[-1] - q_ref[0])``: how far the
    joint goes past the target (rad). For a joint whose reference does not move (``s = 0``) it
    is the largest absolute deviation from the target.

    Parameters
    ----------
    q, q_ref : array_like, shape (N,) or (N, n_joints)

    Returns
    -------
    float or ndarray, shape (n_joints,)
        Non-negative overshoot in the units of ``q``.
    """
    _errors(q, q_ref)
    q_arr = np.asarray(q, dtype=float)
    r_arr = np.asarray(q_ref, dtype=float)
    final = r_arr[-1]
    direction = np.sign(final - r_arr[0])
    past = direction * (q_arr - final)
    still = np.abs(q_arr - final)
    value = np.where(direction != 0, np.max(past, axis=0), np.max(still, axis=0))
    return np.maximum(value, 0.0)


def tracking_time(
    t: ArrayLike, q: ArrayLike, q_ref: ArrayLike, band: float | ArrayLike
) -> NDArray[np.float64] | float:
    """First time after which ``|q_ref - q| <= band`` holds until the end of the run.

    This is the precise meaning hedgedyn gives to the paper's "each link tracks the expected
    trajectory at about 2.1, 2.5, 2.2, 2.0 s" (section 5). A joint whose error is inside the band
    from the start has tracking time ``t[0]``; one that never settles has ``inf``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, increasing (s).
    q, q_ref : array_like, shape (N,) or (N, n_joints)
    band : float or array_like, shape (n_joints,)
        Half-width of the band (rad), positive.

    Returns
    -------
    float or ndarray, shape (n_joints,)
        Tracking time (s), ``inf`` where the error leaves the band at the last sample.
    """
    e = np.abs(_errors(q, q_ref))
    t_arr = np.asarray(t, dtype=float)
    if t_arr.shape != (e.shape[0],):
        raise InputError(f"t has shape {t_arr.shape}, expected ({e.shape[0]},)")
    if not np.all(np.isfinite(t_arr)):
        raise InputError(
            f"t must be finite, got a non-finite time at index {np.argmin(np.isfinite(t_arr))}"
        )
    if np.any(np.diff(t_arr) <= 0):
        raise InputError("t must be strictly increasing")
    band_arr = np.asarray(band, dtype=float)
    if not np.all(np.isfinite(band_arr)) or np.any(band_arr <= 0):
        raise InputError(f"band must be positive and finite, got {band!r}")
    outside = e > band_arr
    e2 = outside if outside.ndim == 2 else outside[:, None]
    result = np.empty(e2.shape[1])
    for j in range(e2.shape[1]):
        idx = np.flatnonzero(e2[:, j])
        if idx.size == 0:
            result[j] = t_arr[0]
        elif idx[-1] == len(t_arr) - 1:
            result[j] = np.inf
        else:
            result[j] = t_arr[idx[-1] + 1]
    return result if outside.ndim == 2 else float(result[0])


@dataclass(frozen=True, slots=True)
class TrackingMetrics:
    """Per-joint tracking metrics of one run (all in rad, times in s)."""

    mae: NDArray[np.float64]
    """Mean absolute error per joint (rad), Table 1."""
    rmse: NDArray[np.float64]
    """Root mean square error per joint (rad), Table 1."""
    max_error: NDArray[np.float64]
    """Largest absolute error per joint (rad)."""
    overshoot: NDArray[np.float64]
    """Overshoot past the final reference per joint (rad)."""
    tracking_time: NDArray[np.float64]
    """Time after which the error stays within ``band`` (s); ``inf`` if it never does."""
    band: float
    """Band used for :attr:`tracking_time` (rad)."""
    complete: bool = True
    """False for the metrics of a failed run's kept samples
    (:meth:`~hedgedyn.simulation.result.SimulationResult.metrics` with ``partial=True``): not
    the run's metrics, those of the part before it stopped."""

    def as_dict(self) -> dict[str, list[float] | float | bool]:
        """Return the metrics as plain lists (JSON-friendly); ``"complete": False`` is added
        for the metrics of a failed run's kept samples."""
        extra: dict[str, bool] = {} if self.complete else {"complete": False}
        return {
            "mae": [float(x) for x in self.mae],
            "rmse": [float(x) for x in self.rmse],
            "max_error": [float(x) for x in self.max_error],
            "overshoot": [float(x) for x in self.overshoot],
            "tracking_time": [float(x) for x in self.tracking_time],
            "band": float(self.band),
            **extra,
        }


def tracking_metrics(
    t: ArrayLike, q: ArrayLike, q_ref: ArrayLike, *, band: float = 0.01
) -> TrackingMetrics:
    """All metrics of one run, per joint.

    Parameters
    ----------
    t : array_like, shape (N,)
    q, q_ref : array_like, shape (N, n_joints)
    band : float, optional
        Band of :func:`tracking_time` in rad; 0.01 rad (0.57 degrees) by default, a choice of
        ours: the paper does not state its criterion.
    """
    q2 = np.atleast_2d(np.asarray(q, dtype=float).T).T
    r2 = np.atleast_2d(np.asarray(q_ref, dtype=float).T).T
    return TrackingMetrics(
        mae=np.atleast_1d(mae(q2, r2)),
        rmse=np.atleast_1d(rmse(q2, r2)),
        max_error=np.atleast_1d(max_abs_error(q2, r2)),
        overshoot=np.atleast_1d(overshoot(q2, r2)),
        tracking_time=np.atleast_1d(tracking_time(t, q2, r2, band)),
        band=float(band),
    )


#: The metrics whose numerical error :class:`MetricError` estimates (the tracking time is a
#: first crossing of a band, not a smooth function of the trajectory: it has none).
ERROR_METRICS: tuple[str, ...] = ("mae", "rmse", "max_error", "overshoot")


@dataclass(frozen=True, slots=True)
class MetricError:
    """Estimated numerical (integration) error of a run's metrics, per metric and joint.

    Made by :func:`metric_error` from the run and a *check run*: the same loop integrated
    more accurately (:mod:`hedgedyn.simulation.accuracy`). Each field is an absolute error
    estimate in the metric's unit (rad), shape (n_joints,).
    """

    mae: NDArray[np.float64]
    """Estimated error of the MAE per joint (rad)."""
    rmse: NDArray[np.float64]
    """Estimated error of the RMSE per joint (rad)."""
    max_error: NDArray[np.float64]
    """Estimated error of the largest absolute error per joint (rad)."""
    overshoot: NDArray[np.float64]
    """Estimated error of the overshoot per joint (rad)."""
    check: TrackingMetrics
    """The check run's metrics."""
    method: str
    """How the estimate was made, e.g. ``"IDAS tolerances / 100"`` or
    ``"Richardson, RK4 substeps 2 -> 4 (order 4)"``."""
    setting: str = ""
    """The tolerances (or steps) of the run whose error this is, e.g. ``"reltol 1e-06"``."""

    def relative(self, metrics: TrackingMetrics, name: str = "mae") -> NDArray[np.float64]:
        """The error of metric ``name`` relative to its value, per joint.

        A zero value with a zero error gives 0; a zero value with a nonzero error, ``inf``.

        Raises
        ------
        hedgedyn.errors.InputError
            If ``name`` is not one of :data:`ERROR_METRICS`.
        """
        if name not in ERROR_METRICS:
            raise InputError(f"name must be one of {ERROR_METRICS}, got {name!r}")
        err = np.asarray(getattr(self, name), dtype=float)
        value = np.abs(np.asarray(getattr(metrics, name), dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(err == 0, 0.0, err / value)
        return np.where(np.isnan(rel), np.inf, rel)

    def resolved(
        self,
        metrics: TrackingMetrics,
        *,
        rtol: float = 0.01,
        names: tuple[str, ...] = ("mae", "rmse"),
    ) -> NDArray[np.bool_]:
        """Per joint: whether every metric of ``names`` has an error below ``rtol`` of it.

        Parameters
        ----------
        metrics : TrackingMetrics
            The metrics of the run this error belongs to.
        rtol : float
            Largest relative error that counts as resolved, in (0, 1); 1 % by default.
        names : tuple of str
            Metrics to check, from :data:`ERROR_METRICS` (Table 1's MAE and RMSE by default).

        Raises
        ------
        hedgedyn.errors.InputError
            If ``rtol`` is not in (0, 1) or a name is unknown.
        """
        if not (np.isfinite(rtol) and 0 < rtol < 1):
            raise InputError(f"rtol must be in (0, 1), got {rtol!r}")
        ok = np.ones(np.shape(self.mae), dtype=bool)
        for name in names:
            ok &= self.relative(metrics, name) < rtol
        return ok

    def as_dict(self) -> dict[str, list[float] | str]:
        """The estimates as plain lists (JSON-friendly), with the method and setting."""
        out: dict[str, list[float] | str] = {
            name: [float(x) for x in getattr(self, name)] for name in ERROR_METRICS
        }
        out["method"] = self.method
        out["setting"] = self.setting
        return out


def metric_error(
    metrics: TrackingMetrics,
    check: TrackingMetrics,
    *,
    method: str,
    setting: str = "",
    richardson: tuple[float, int] | None = None,
) -> MetricError:
    r"""The error estimate of ``metrics`` from those of a more accurate ``check`` run.

    Without ``richardson`` the check run is taken as exact: the error of each metric is
    :math:`|m - m_c|` (a run with every tolerance 100x tighter has an error about 100x
    smaller, so this overstates the error by about 1 %). With ``richardson = (r, p)`` the
    check run took ``r`` times more steps of a method of order ``p``; the error of the
    coarse run is then :math:`|m - m_c|\, r^p / (r^p - 1)` (Richardson extrapolation,
    exact in the asymptotic range).

    Parameters
    ----------
    metrics, check : TrackingMetrics
        The metrics of the run and of its check run (same joints).
    method, setting : str
        Recorded in the result (:class:`MetricError`).
    richardson : (float, int), optional
        Step ratio ``r > 1`` and order ``p >= 1``.

    Returns
    -------
    MetricError

    Raises
    ------
    hedgedyn.errors.InputError
        On metrics of different shapes, or a bad ``richardson``.
    """
    if np.shape(metrics.mae) != np.shape(check.mae):
        raise InputError(
            f"the run has {np.size(metrics.mae)} joints, its check run {np.size(check.mae)}"
        )
    scale = 1.0
    if richardson is not None:
        r, p = richardson
        if not (np.isfinite(r) and r > 1 and int(p) == p and p >= 1):
            raise InputError(f"richardson must be (ratio > 1, order >= 1), got {richardson!r}")
        scale = r**p / (r**p - 1)
    err = {
        name: scale
        * np.abs(
            np.asarray(getattr(metrics, name), dtype=float)
            - np.asarray(getattr(check, name), dtype=float)
        )
        for name in ERROR_METRICS
    }
    return MetricError(**err, check=check, method=method, setting=setting)
