"""The result of every run: :class:`SimulationResult`, one layout for every engine.

Closed-loop runs (:func:`hedgedyn.simulate`) and open-loop runs
(:func:`hedgedyn.simulation.simulate_open_loop`) return the same frozen type. Arrays have time
along the first axis and ``len(t)`` rows; per-joint arrays have ``n_joints`` columns.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from hedgedyn.errors import IncompleteRunError, InputError, InputTypeError
from hedgedyn.simulation import animation
from hedgedyn.simulation.metrics import MetricError, TrackingMetrics, tracking_metrics

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["SIGNAL_UNITS", "Reference", "SimulationResult"]

#: Units of the named plant signals and logs that results carry (for tables and exports).
SIGNAL_UNITS: Mapping[str, str] = {
    "tau": "N m",
    "p_load": "Pa",
    "p1": "Pa",
    "p2": "Pa",
    "flow": "m^3/s",
    "flow_load": "m^3/s",
    "flow1": "m^3/s",
    "flow2": "m^3/s",
    "q_valve": "m^3/s",
    "u_hold": "V",
    "u_ff": "V",
}
_GAIN_UNITS = (("Kp", "V/rad"), ("Ki", "V/(rad s)"), ("Kd", "V s/rad"))


class Reference(Protocol):
    """A reference trajectory: ``ref(t) -> (q, qd, qdd)``, vectorised over ``t``.

    E.g. :class:`hedgedyn.kinematics.QuinticTrajectory`; for ``t`` of shape (N,) each of
    ``q, qd, qdd`` has shape (N, n_joints).
    """

    def __call__(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]: ...


@dataclass(frozen=True, slots=True)
class SimulationResult:
    """The samples of one run.

    ``u[k]`` is the input computed at ``t[k]`` and held over ``[t[k], t[k+1])``; the last row
    is computed (closed loop) or repeated (open loop) but not applied.
    """

    t: NDArray[np.float64]
    """Sample times (s), shape (K+1,)."""
    q: NDArray[np.float64]
    """Joint angles (rad), shape (K+1, n_joints)."""
    qd: NDArray[np.float64]
    """Joint velocities (rad/s)."""
    q_ref: NDArray[np.float64] | None
    """Reference angles (rad); None for an open-loop run."""
    qd_ref: NDArray[np.float64] | None
    """Reference velocities (rad/s); None for an open-loop run."""
    u: NDArray[np.float64]
    """Valve voltages (V) at each sample."""
    x: NDArray[np.float64]
    """Full plant state, shape (K+1, n_states)."""
    logs: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    """What the controller logs at each sample, by name, each ``(K+1, *shape)`` (a PID logs
    ``"gains"``, (K+1, 3, n_joints)); empty for an open-loop run."""
    signals: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    """Further named plant signals, e.g. ``"tau"`` (N m) and ``"p_load"`` (Pa)."""
    stats: Mapping[str, Any] = field(default_factory=dict)
    """Solver statistics and the engine's name (``stats["engine"]``)."""
    success: bool = True
    """Whether the run reached its final time inside the model's domain."""
    message: str = ""
    """Empty on success, else why the run stopped (time and solver's message)."""
    controller: str = ""
    """Name of the controller (empty for an open-loop run)."""
    metric_error: MetricError | None = None
    """Estimated numerical error of :meth:`metrics`, when the run was asked for it
    (``hd.simulate(..., error_estimate=True)``, :mod:`hedgedyn.simulation.accuracy`);
    None otherwise."""

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking error ``q_ref - q`` (rad).

        Raises
        ------
        hedgedyn.errors.InputError
            For an open-loop run, which has no reference.
        """
        if self.q_ref is None:
            raise InputError("this run has no reference (open loop): no tracking error")
        return self.q_ref - self.q

    @property
    def gains(self) -> NDArray[np.float64]:
        """The PID-family gains ``(Kp, Ki, Kd)`` at each sample, shape (K+1, 3, n_joints).

        Raises
        ------
        hedgedyn.errors.InputError
            If the controller did not log gains (it is not a PID-family law).
        """
        try:
            return self.logs["gains"]
        except KeyError:
            raise InputError(
                f"controller {self.controller!r} does not log gains (it logs "
                f"{sorted(self.logs) or 'nothing'})"
            ) from None

    @property
    def tau(self) -> NDArray[np.float64]:
        """Actuator torques (N m), shape (K+1, n_joints), if the plant reports them.

        Raises
        ------
        hedgedyn.errors.InputError
            If the plant does not report joint torques.
        """
        try:
            return self.signals["tau"]
        except KeyError:
            raise InputError("this plant does not report joint torques") from None

    def to_pandas(self, *, wide: bool = False) -> pd.DataFrame:
        """The time series as a :class:`pandas.DataFrame`.

        Parameters
        ----------
        wide : bool
            False (default): *tidy* (long) form, one row per time, signal and joint, with
            columns ``t`` (s), ``signal``, ``joint`` (1-based), ``value`` and ``unit``.
            True: one row per time (index ``t``), columns ``(signal, joint)``.

        Returns
        -------
        pandas.DataFrame
            The series, with the units by signal in ``df.attrs["units"]``.

        Raises
        ------
        hedgedyn.errors.InputTypeError
            If ``wide`` is not True or False.

        Notes
        -----
        Signals: ``q``, ``qd``, ``q_ref``, ``qd_ref``, ``error``, ``u`` and every plant signal
        (``tau``, ``p_load``, ...) and logged quantity (a PID's gains as ``Kp``, ``Ki``,
        ``Kd``). Units are in the ``unit`` column (tidy) and in ``df.attrs["units"]``.
        """
        if not isinstance(wide, bool | np.bool_):
            raise InputTypeError(f"wide must be True or False, got {wide!r}")
        # pandas (0.2 s of import) only when a table is asked for
        import pandas as pd

        series = self._series()
        units = {name: unit for name, (_, unit) in series.items()}
        if wide:
            cols = {
                (name, j + 1): values[:, j]
                for name, (values, _) in series.items()
                for j in range(values.shape[1])
            }
            df = pd.DataFrame(cols, index=pd.Index(self.t, name="t"))
            df.columns = pd.MultiIndex.from_tuples(df.columns, names=["signal", "joint"])
        else:
            k = self.t.size
            frames = []
            for name, (values, unit) in series.items():
                n = values.shape[1]
                frames.append(
                    pd.DataFrame(
                        {
                            "t": np.repeat(self.t, n),
                            "signal": name,
                            "joint": np.tile(np.arange(1, n + 1), k),
                            "value": values.reshape(-1),
                            "unit": unit,
                        }
                    )
                )
            df = pd.concat(frames, ignore_index=True)
            df["signal"] = df["signal"].astype("category")
        df.attrs["units"] = units
        df.attrs["controller"] = self.controller
        df.attrs["engine"] = str(self.stats.get("engine", ""))
        return df

    def _series(self) -> dict[str, tuple[NDArray[np.float64], str]]:
        out: dict[str, tuple[NDArray[np.float64], str]] = {
            "q": (self.q, "rad"),
            "qd": (self.qd, "rad/s"),
        }
        if self.q_ref is not None and self.qd_ref is not None:
            out["q_ref"] = (self.q_ref, "rad")
            out["qd_ref"] = (self.qd_ref, "rad/s")
            out["error"] = (self.q_ref - self.q, "rad")
        out["u"] = (self.u, "V")
        for name, values in self.signals.items():
            arr = np.asarray(values, dtype=float)
            if arr.ndim == 2 and arr.shape[0] == self.t.size:
                out[name] = (arr, SIGNAL_UNITS.get(name, ""))
        for name, values in self.logs.items():
            arr = np.asarray(values, dtype=float)
            if name == "gains" and arr.ndim == 3 and arr.shape[1] == 3:
                for i, (label, unit) in enumerate(_GAIN_UNITS):
                    out[label] = (arr[:, i, :], unit)
            elif arr.ndim == 2:
                out[name] = (arr, SIGNAL_UNITS.get(name, ""))
            else:
                out[name] = (arr.reshape(arr.shape[0], -1), SIGNAL_UNITS.get(name, ""))
        return out

    def _joints(self, joints: object) -> list[int]:
        """``joints`` of :meth:`plot`, checked: 1-based joint numbers, at least one."""
        want = f"a sequence of 1-based joint numbers (integers in 1..{self.n_joints})"
        if isinstance(joints, (str, bytes)) or not isinstance(joints, Sequence | np.ndarray):
            raise InputTypeError(f"joints must be {want}, got {joints!r}")
        items = list(joints)
        wrong = [j for j in items if isinstance(j, bool) or not isinstance(j, int | np.integer)]
        if wrong:
            raise InputTypeError(f"joints must be {want}, got {joints!r} (not integers: {wrong})")
        js = [int(j) for j in items]
        bad = [j for j in js if not 1 <= j <= self.n_joints]
        if bad or not js:
            raise InputError(f"joints must be {want}, got {joints!r}")
        return js

    def plot(self, *, joints: Sequence[int] | None = None, figure: Figure | None = None) -> Figure:
        """Tracking and tracking error per joint, as a matplotlib Figure (no pyplot state).

        Parameters
        ----------
        joints : sequence of int, optional
            1-based joints to draw (all by default).
        figure : matplotlib.figure.Figure, optional
            Draw into this figure (e.g. ``plt.figure()``); a new one otherwise.

        Returns
        -------
        matplotlib.figure.Figure
            Two rows: angle and reference (rad), and the tracking error (rad), one column per
            joint. Save it with ``fig.savefig("run.pdf")`` (PNG, SVG and PDF work).

        Raises
        ------
        hedgedyn.errors.InputTypeError
            If ``joints`` is not a sequence of integers (e.g. names, or a string).
        hedgedyn.errors.InputError
            If a joint number is outside ``1..n_joints``, or none is given.
        """
        # matplotlib (0.25 s of import) only when a figure is asked for
        from matplotlib.figure import Figure

        js = list(range(1, self.n_joints + 1)) if joints is None else self._joints(joints)
        fig = Figure(figsize=(3.2 * len(js), 5.0)) if figure is None else figure
        axes = fig.subplots(2, len(js), squeeze=False, sharex=True)
        for c, j in enumerate(js):
            top, bottom = axes[0, c], axes[1, c]
            top.plot(self.t, self.q[:, j - 1], label="q")
            if self.q_ref is not None:
                top.plot(self.t, self.q_ref[:, j - 1], "--", label="q_ref")
                bottom.plot(self.t, self.error[:, j - 1])
            top.set_title(f"joint {j}")
            bottom.set_xlabel("t (s)")
            if c == 0:
                top.set_ylabel("angle (rad)")
                bottom.set_ylabel("error (rad)")
                top.legend(loc="best", fontsize="small")
        label = self.controller or "open loop"
        fig.suptitle(f"{label} ({self.stats.get('engine', '')})")
        fig.tight_layout()
        return fig

    def animate(
        self,
        path: str | os.PathLike[str],
        *,
        fps: float = 20.0,
        speed: float = 1.0,
        show_reference: bool = True,
        view: str | Sequence[float] = "iso",
        time: float | None = None,
        dpi: float = 100.0,
    ) -> Path:
        """Write the arm following this run: ``.gif``, ``.mp4``, one frame ``.png``, or an
        interactive 3-D view ``.html`` (:func:`hedgedyn.simulation.animation.animate`).

        Each frame draws the arm's joint frames and the trimming head at the run's angles,
        the reference pose as a ghost, the time and each joint's tracking error. A run of
        ``D`` seconds has ``floor(D * fps / speed) + 1`` frames, frame ``k`` at run time
        ``t[0] + k * speed / fps``.

        Parameters
        ----------
        path : str or os.PathLike
            The file; the suffix picks the kind. Its folder must exist.
        fps : float
            Frames per second of playback.
        speed : float
            Seconds of the run per second of playback (0.5: slow motion).
        show_reference : bool
            Draw the reference as a ghost (ignored for an open-loop run).
        view : str or (float, float)
            ``"iso"``, ``"front"``, ``"side"``, ``"top"`` or (elevation, azimuth) in degrees.
        time : float, optional
            The run time a ``.png`` shows and the ``.html`` view opens at; by default the
            frame where the tool tip is farthest from the reference's.
        dpi : float
            Resolution of the raster outputs.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        hedgedyn.errors.InputError
            On an unknown suffix, a missing folder or a bad option (the value named).
        hedgedyn.errors.MissingDependencyError
            For ``.mp4`` without ``ffmpeg`` on ``PATH``.

        Examples
        --------
        >>> res.animate("run.gif", fps=10, speed=2.0)  # doctest: +SKIP
        >>> res.animate("run.html")  # doctest: +SKIP
        """
        return animation.animate(
            self,
            path,
            fps=fps,
            speed=speed,
            show_reference=show_reference,
            view=view,
            time=time,
            dpi=dpi,
        )

    def metrics(self, *, band: float = 0.01, partial: bool = False) -> TrackingMetrics:
        """Tracking metrics of the run (Table 1: MAE, RMSE; see :mod:`.metrics`).

        A run that failed (``success`` false) has no metrics of its own: over the samples it
        kept, a run that stopped early reads as good tracking (one that failed at its start
        as perfect tracking), so this raises unless ``partial`` asks for them.

        Parameters
        ----------
        band : float
            Band of the tracking time (rad).
        partial : bool
            For a failed run, the metrics of the samples it kept, flagged
            ``complete=False`` (and still an error if it kept none).

        Raises
        ------
        hedgedyn.errors.IncompleteRunError
            If the run failed (naming the time it reached and why) and ``partial`` is false,
            or it kept no sample.
        hedgedyn.errors.InputError
            For an open-loop run, which has no reference.
        """
        if self.q_ref is None:
            raise InputError("this run has no reference (open loop): no tracking metrics")
        if not self.success and (not partial or self.t.size == 0):
            reached = float(self.t[-1]) if self.t.size else float(self.stats.get("t_reached", 0))
            kept = (
                f"{self.t.size} samples kept; metrics(partial=True) gives theirs"
                if self.t.size
                else "no sample kept"
            )
            raise IncompleteRunError(
                f"no tracking metrics: the run of {self.controller or 'the controller'!r} did "
                f"not finish ({kept}); {self.message}",
                reached,
            )
        m = tracking_metrics(self.t, self.q, self.q_ref, band=band)
        return m if self.success else replace(m, complete=False)
