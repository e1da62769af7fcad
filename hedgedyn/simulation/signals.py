"""Signals between the plant and the controller: torque disturbances and sensor models.

Each is a callable that :func:`hedgedyn.simulate` accepts: a disturbance ``d(t) -> tau_d``
(N m, one per joint) and a sensor model ``m(t, q) -> q_measured`` (rad). Random signals are
generated once, on the run's sample grid, from a seed, so runs are deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._checks import real_number
from hedgedyn.errors import InputError, InputTypeError

__all__ = [
    "NOISE_FILTER_ORDER",
    "BandLimitedNoise",
    "SensorModel",
    "SinusoidDisturbance",
    "StepDisturbance",
    "joint_vector",
]

#: Order of the Butterworth low-pass that band-limits the disturbance noise (assumed, 2nd
#: order, a -40 dB/decade roll-off, is the usual shaping filter of band-limited noise).
NOISE_FILTER_ORDER: Final[int] = 2
_N_JOINTS: Final[int] = 4
# the CasADi sensor map of SensorModel.casadi_sensor, built once
_SENSORS: dict[str, ca.Function] = {}


def _grid_size(dt: float, t_final: float) -> tuple[float, int]:
    """Checked ``dt`` and the number of grid points ``0, dt, ..., t_final``."""
    step, end = real_number(dt, "dt"), real_number(t_final, "t_final")
    if step <= 0 or end <= 0:
        raise InputError(f"dt and t_final must be positive, got dt={dt!r}, t_final={t_final!r}")
    return step, round(end / step) + 1


def _seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputTypeError(f"seed must be an integer, got {seed!r}")
    return int(seed)


def joint_vector(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """A finite scalar (broadcast) or 4-vector as a read-only array, or an error."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(f"{name} must be {_N_JOINTS} real numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(_N_JOINTS, float(arr))
    if arr.shape != (_N_JOINTS,) or not np.all(np.isfinite(arr)):
        raise InputError(
            f"{name} must be a finite scalar or shape ({_N_JOINTS},) array, got {value!r}"
        )
    arr.setflags(write=False)
    return arr


# ---------------------------------------------------------------------------- disturbances
@dataclass(frozen=True, slots=True, eq=False)
class StepDisturbance:
    r"""A step of torque: :math:`\tau_d(t) = a` for :math:`t \ge t_s`, else 0.

    Parameters
    ----------
    amplitude : array_like, shape (4,) or scalar
        Torque after the step (N m), per joint.
    time : float
        Step time :math:`t_s` (s), >= 0.
    """

    amplitude: NDArray[np.float64]
    time: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", joint_vector("amplitude", self.amplitude))
        t = real_number(self.time, "time")
        if t < 0:
            raise InputError(f"time must be >= 0 s, got {self.time!r}")
        object.__setattr__(self, "time", t)

    def __call__(self, t: float) -> NDArray[np.float64]:
        """Disturbance torque (N m, shape (4,)) at time ``t`` (s)."""
        return self.amplitude if t >= self.time else np.zeros(_N_JOINTS)

    def samples(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The torque at the times ``t`` (shape (N,)): shape (N, 4) (N m), vectorised."""
        return np.where(np.asarray(t)[:, None] >= self.time, self.amplitude, 0.0)

    def casadi(self, t: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The torque as a CasADi expression of the time (for the ``"continuous"`` engine)."""
        return ca.if_else(t >= self.time, ca.DM(self.amplitude), ca.DM.zeros(_N_JOINTS))


@dataclass(frozen=True, slots=True, eq=False)
class SinusoidDisturbance:
    r""":math:`\tau_d(t) = a \sin(2\pi f t + \varphi)`, the same phase on every joint.

    Parameters
    ----------
    amplitude : array_like, shape (4,) or scalar
        Amplitude (N m), per joint.
    frequency : float
        Frequency :math:`f` (Hz), >= 0.
    phase : float
        Phase :math:`\varphi` (rad).
    """

    amplitude: NDArray[np.float64]
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", joint_vector("amplitude", self.amplitude))
        f = real_number(self.frequency, "frequency")
        if f < 0:
            raise InputError(f"frequency must be >= 0 Hz, got {self.frequency!r}")
        object.__setattr__(self, "frequency", f)
        object.__setattr__(self, "phase", real_number(self.phase, "phase"))

    def __call__(self, t: float) -> NDArray[np.float64]:
        """Disturbance torque (N m, shape (4,)) at time ``t`` (s)."""
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t + self.phase)

    #: Smooth in time: the ``"continuous"`` engine puts :meth:`casadi` into its DAE.
    smooth = True

    def samples(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The torque at the times ``t`` (shape (N,)): shape (N, 4) (N m), vectorised."""
        phase = 2.0 * np.pi * self.frequency * np.asarray(t) + self.phase
        return np.sin(phase)[:, None] * self.amplitude

    def casadi(self, t: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The torque as a CasADi expression of the time (for the ``"continuous"`` engine)."""
        return ca.DM(self.amplitude) * ca.sin(2.0 * math.pi * self.frequency * t + self.phase)


def _grid_index(t: float, dt: float, n: int, what: str) -> int:
    k = round(t / dt)
    if not (0 <= k < n) or abs(k * dt - t) > 1e-6 * dt:
        raise InputError(
            f"{what} is defined on the grid k * {dt:g} s, k = 0..{n - 1}; got t = {t!r} s"
        )
    return k


def _grid_indices(t: NDArray[np.float64], dt: float, n: int, what: str) -> NDArray[np.int64]:
    ta = np.asarray(t, dtype=float)
    k = np.rint(ta / dt).astype(np.int64)
    bad = (k < 0) | (k >= n) | (np.abs(k * dt - ta) > 1e-6 * dt)
    if np.any(bad):
        _grid_index(float(ta[np.argmax(bad)]), dt, n, what)  # raises with the first bad time
    return k


class BandLimitedNoise:
    r"""Band-limited Gaussian noise torque, generated once on the sampling grid.

    White Gaussian noise :math:`w_k \sim N(0, 1)` (NumPy ``default_rng(seed)``, one stream per
    joint) is filtered by a Butterworth low-pass of order :data:`NOISE_FILTER_ORDER` and cut-off
    ``bandwidth`` (:func:`scipy.signal.butter`, second-order sections, applied causally by
    :func:`scipy.signal.sosfilt` from a warm-up of ``10 / bandwidth`` s so that the start is
    stationary), then scaled so that the *stationary* standard deviation is ``std``: the scale is
    :math:`\sigma / \sqrt{\sum_k h_k^2}` with the filter's impulse response :math:`h`.

    Parameters
    ----------
    std : array_like, shape (4,) or scalar
        Stationary standard deviation (N m), per joint, >= 0.
    bandwidth : float
        Cut-off frequency (Hz), below the Nyquist frequency ``0.5 / dt``.
    t_final : float
        Last time the noise is needed (s).
    dt : float
        Sampling period (s) of the grid.
    seed : int
        Seed of the generator; the same seed gives the same noise.

    Raises
    ------
    ValueError
        On a non-positive ``dt`` or ``t_final``, a negative ``std``, a bandwidth outside
        ``(0, 0.5/dt)``, or (when called) a time off the grid.
    """

    __slots__ = ("_values", "bandwidth", "dt", "seed", "std")

    def __init__(
        self, std: ArrayLike, bandwidth: float, *, t_final: float, dt: float, seed: int
    ) -> None:
        from scipy import signal

        self.std = joint_vector("std", std)
        if np.any(self.std < 0):
            raise InputError(f"std must be >= 0 N m, got {self.std.tolist()}")
        self.dt, n = _grid_size(dt, t_final)
        self.bandwidth = real_number(bandwidth, "bandwidth")
        nyquist = 0.5 / self.dt
        if not 0 < self.bandwidth < nyquist:
            raise InputError(
                f"bandwidth must lie in (0, {nyquist:g}) Hz (the Nyquist frequency of dt), "
                f"got {bandwidth!r}"
            )
        self.seed = _seed(seed)
        sos = signal.butter(NOISE_FILTER_ORDER, self.bandwidth, fs=1.0 / self.dt, output="sos")
        warm = math.ceil(10.0 / self.bandwidth / self.dt)
        rng = np.random.default_rng(self.seed)
        white = rng.standard_normal((warm + n, _N_JOINTS))
        filtered = signal.sosfilt(sos, white, axis=0)[warm:]
        impulse = np.zeros(max(warm, 2))
        impulse[0] = 1.0
        gain = math.sqrt(float(np.sum(signal.sosfilt(sos, impulse) ** 2)))
        values = filtered * (self.std / gain)
        values.setflags(write=False)
        self._values = values

    @property
    def values(self) -> NDArray[np.float64]:
        """The noise on the grid, shape (K+1, 4) (N m), read-only."""
        return self._values

    def __call__(self, t: float) -> NDArray[np.float64]:
        """Disturbance torque (N m, shape (4,)) at grid time ``t`` (s)."""
        return self._values[_grid_index(t, self.dt, len(self._values), "the noise")]

    def samples(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The torque at grid times ``t`` (shape (N,)): shape (N, 4) (N m), vectorised."""
        return self._values[_grid_indices(t, self.dt, len(self._values), "the noise")]


# ---------------------------------------------------------------------------- sensor
class SensorModel:
    r"""Angle sensors with additive white noise and quantisation.

    :math:`q_{m,k} = \Delta\,\operatorname{round}((q_k + n_k)/\Delta)` with
    :math:`n_k \sim N(0, \sigma^2)` independent per sample and joint (drawn once on the grid
    from ``default_rng(seed)``) and resolution :math:`\Delta` (no quantisation when 0). An
    encoder of :math:`b` bits per turn has :math:`\Delta = 2\pi/2^b`.

    Parameters
    ----------
    noise_std : float
        :math:`\sigma` (rad), >= 0.
    resolution : float
        :math:`\Delta` (rad), >= 0.
    t_final, dt : float
        Grid of the noise (s).
    seed : int
    """

    __slots__ = ("_noise", "dt", "noise_std", "resolution", "seed")

    def __init__(
        self, noise_std: float, resolution: float, *, t_final: float, dt: float, seed: int
    ) -> None:
        self.noise_std = real_number(noise_std, "noise_std")
        self.resolution = real_number(resolution, "resolution")
        if self.noise_std < 0 or self.resolution < 0:
            raise InputError(
                f"noise_std and resolution must be >= 0 rad, got {noise_std!r}, {resolution!r}"
            )
        self.dt, n = _grid_size(dt, t_final)
        self.seed = _seed(seed)
        noise = np.random.default_rng(self.seed).standard_normal((n, _N_JOINTS)) * self.noise_std
        noise.setflags(write=False)
        self._noise = noise

    def __call__(self, t: float, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Measured angles (rad, shape (4,)) at grid time ``t`` for true angles ``q``."""
        qm = q + self._noise[_grid_index(t, self.dt, len(self._noise), "the sensor noise")]
        if self.resolution > 0:
            qm = self.resolution * np.round(qm / self.resolution)
        return qm

    def casadi_sensor(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], ca.Function]:
        r"""The sensor for compiled loops: its inputs on the grid ``t`` and its CasADi map.

        Returns ``(samples, sensor)``: ``samples`` (len(t), 5) the noise :math:`n_k` (rad, 4
        columns) and the resolution :math:`\Delta` (rad, repeated), and ``sensor(q, m) ->
        q_m`` the quantised sum, one Function for every SensorModel (the resolution is an
        input, so a sweep over resolutions reuses one compiled loop). The same values as
        :meth:`__call__` except at exact half-steps, where NumPy rounds to even and this rounds
        up (a set of measure zero). The ``"rk4"`` engine feeds the samples as input rows.
        """
        idx = _grid_indices(t, self.dt, len(self._noise), "the sensor noise")
        samples = np.column_stack([self._noise[idx], np.full(len(idx), self.resolution)])
        return samples, _sensor_function()


def _sensor_function() -> ca.Function:
    if "sensor" not in _SENSORS:
        q, m = ca.SX.sym("q", _N_JOINTS), ca.SX.sym("m", _N_JOINTS + 1)
        x, res = q + m[:_N_JOINTS], m[_N_JOINTS]
        safe = ca.if_else(res > 0, res, 1.0)  # both branches are evaluated: keep them finite
        qm = ca.if_else(res > 0, safe * ca.floor(x / safe + 0.5), x)
        _SENSORS["sensor"] = ca.Function("sensor", [q, m], [qm], ["q", "m"], ["q_m"])
    return _SENSORS["sensor"]


# ---------------------------------------------------------------------------- scenario
