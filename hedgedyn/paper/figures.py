"""Figures 10 and 11 of the seed paper: tracking and tracking error of the four joints.

Both take the results of several controllers on the same scenario, e.g. the mapping
``{"PID": res_pid, "FPID": res_fpid, "ANFIS-PID": res_anfis}`` that
:func:`hedgedyn.paper.table1.run_table1` returns, and draw one panel per joint as the paper does.
The figures are :class:`matplotlib.figure.Figure` objects made without pyplot (no global state,
no display needed); :func:`save_figures` writes them as PNG, SVG and PDF.

On a full joint's motion (about 1 rad) the controllers' tracking errors (milliradians) and
their differences are far below a pixel, so in the paper's layout the three curves lie on top
of each other. Each panel of :func:`figure10` therefore carries an inset that zooms in on the
moment the controllers differ most (:func:`zoom_window`), with the reference inside the zoom:
there the controllers are seen apart from each other and from what they track, as far as the
scale of the tracking error allows (two controllers closer than about 1 % of their error,
as the FPID and the PID of Table 1 are, still overlap); :func:`figure11` shows the errors
themselves.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np
from numpy.typing import NDArray

from hedgedyn._io import atomic_write, make_output_dir
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.simulation.result import SimulationResult

if TYPE_CHECKING:  # matplotlib is imported where a figure is made: ``import hedgedyn`` stays fast
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["FORMATS", "figure10", "figure11", "figure_paths", "save_figures", "zoom_window"]

#: File formats :func:`save_figures` writes by default (raster for screens, vector for papers).
FORMATS: Final[tuple[str, ...]] = ("png", "svg", "pdf")

_STYLES = {"PID": "-.", "FPID": "--", "ANFIS-PID": "-"}
# No creation dates in the vector files: the same runs give the same bytes.
_METADATA = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}
_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
#: The zoom's time window: the curves drift by at most this many times the controllers'
#: spread across it (so the spread is at least 1/(1 + 3) = 25 % of the inset's height) ...
_DRIFT_PER_SPREAD: Final[float] = 3.0
#: ... and it covers at most this fraction of the run.
_MAX_WINDOW_FRACTION: Final[float] = 0.1


def _check(results: Mapping[str, SimulationResult]) -> int:
    if not isinstance(results, Mapping) or not all(
        isinstance(r, SimulationResult) for r in results.values()
    ):
        raise InputTypeError(
            f"results must map controller names to SimulationResult, got {type(results).__name__}"
        )
    if not results:
        raise InputError("results is empty: expected at least one controller's SimulationResult")
    if any(r.q_ref is None for r in results.values()):
        raise InputError("an open-loop run has no reference: nothing to track or plot")
    shapes = {r.q.shape[1] for r in results.values()}
    if len(shapes) != 1:
        raise InputError(f"results have different numbers of joints: {sorted(shapes)}")
    return shapes.pop()


def _check_case(case: str | None) -> str | None:
    if case is not None and (not isinstance(case, str) or not _LABEL.fullmatch(case)):
        raise InputError(
            f"case must be a short label of letters, digits, '_', '.' or '-' (it goes into "
            f"file names), got {case!r}"
        )
    return case


def _grid(n: int) -> tuple[Figure, NDArray[np.object_]]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7), layout="constrained")
    rows = int(np.ceil(n / 2))
    axes = np.atleast_1d(fig.subplots(rows, 2, squeeze=False).ravel())
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes


def _title(fig: Figure, number: int, what: str, case: str | None) -> None:
    where = "" if case is None else f", case {case!r}"
    fig.suptitle(f"Figure {number}: {what}{where}")


def zoom_window(
    t: NDArray[np.float64],
    curves: Sequence[NDArray[np.float64]],
    keep: Sequence[NDArray[np.float64]] = (),
) -> tuple[float, float, float, float]:
    """The time and value limits of a zoom in which ``curves`` are apart from each other.

    The window is centred on the sample where the curves' spread (largest minus smallest) is
    largest; its half-width is the largest for which no curve drifts by more than three times
    that spread inside it (at most a tenth of the run; less than a sample if need be, the
    curves being drawn as straight lines between samples), so the spread is at least a
    quarter of the zoom's height (before the margins).

    Parameters
    ----------
    t : ndarray, shape (K+1,)
        Sample times (s).
    curves : sequence of ndarray, each shape (K+1,)
        The curves to separate (e.g. one joint's angle under each controller).
    keep : sequence of ndarray, each shape (K+1,)
        Curves that must lie inside the zoom too (e.g. the reference), without choosing its
        time window: the value limits cover them as well.

    Returns
    -------
    tuple of float
        ``(t_lo, t_hi, y_lo, y_hi)``: the zoom's limits (10 % margin in ``y``).
    """
    t = np.asarray(t, dtype=np.float64)
    Y = np.vstack([np.asarray(c, dtype=np.float64) for c in curves])
    spread = Y.max(axis=0) - Y.min(axis=0)
    k = int(np.argmax(spread))
    s, tc = float(spread[k]), float(t[k])
    duration = float(t[-1] - t[0])
    dt_min = float(np.min(np.diff(t))) if t.size > 1 else 1.0

    def window(tau: float) -> tuple[float, float, NDArray[np.float64]]:
        # The curves are drawn as straight lines between samples: their values in the
        # window are the samples inside it and the linear interpolation at its ends.
        lo, hi = max(float(t[0]), tc - tau), min(float(t[-1]), tc + tau)
        inside = (t > lo) & (t < hi)
        ends = np.array([[np.interp(x, t, y) for x in (lo, hi)] for y in Y])
        return lo, hi, np.hstack([Y[:, inside], ends])

    # The spread anywhere is at most s (its maximum), so the zoom's height is at most
    # drift + s <= 4 s: the curves' spread is at least a quarter of it.
    tau = 1e-6 * dt_min
    best = tau
    while tau <= _MAX_WINDOW_FRACTION * duration / 2:
        values = window(tau)[2]
        if s > 0.0 and np.max(np.ptp(values, axis=1)) > _DRIFT_PER_SPREAD * s:
            break
        best = tau
        tau *= 1.25
    t_lo, t_hi, values = window(best)
    if len(keep):
        lo_hi = (t > t_lo) & (t < t_hi)
        for y in keep:
            y = np.asarray(y, dtype=np.float64)
            ends = [np.interp(x, t, y) for x in (t_lo, t_hi)]
            values = np.concatenate([values.ravel(), y[lo_hi], ends])
    y_lo, y_hi = float(np.min(values)), float(np.max(values))
    pad = 0.1 * (y_hi - y_lo) if y_hi > y_lo else max(1e-9, 1e-6 * abs(y_lo))
    return t_lo, t_hi, y_lo - pad, y_hi + pad


def _inset(ax: Axes, results: Mapping[str, SimulationResult], j: int) -> Axes:
    """Zoom inset of joint ``j``'s panel: the controllers where they differ most."""
    first = next(iter(results.values()))
    t = first.t
    curves = [r.q[:, j] for r in results.values()]
    if len(curves) == 1:  # one controller: separate it from its reference
        curves.append(first.q_ref[:, j])
    # the reference stays inside the zoom: the controllers are seen against what they track
    t_lo, t_hi, y_lo, y_hi = zoom_window(t, curves, keep=[first.q_ref[:, j]])
    rising = first.q_ref[-1, j] >= first.q_ref[0, j]
    # a monotone motion leaves the corner below (rising) or above (falling) its end empty
    box = [0.5, 0.07, 0.46, 0.4] if rising else [0.5, 0.53, 0.46, 0.4]
    inset = ax.inset_axes(box)
    # the samples in the window and one beyond each end (the lines cross the whole zoom)
    i_lo = max(0, int(np.searchsorted(t, t_lo, side="right")) - 1)
    i_hi = min(t.size, int(np.searchsorted(t, t_hi, side="left")) + 1)
    mask = np.zeros(t.size, dtype=bool)
    mask[i_lo:i_hi] = True
    inset.plot(t[mask], first.q_ref[mask, j], color="k", lw=2.5, alpha=0.35)
    for name, res in results.items():
        inset.plot(res.t[mask], res.q[mask, j], _STYLES.get(name, "-"), lw=1.2, label=name)
    inset.set_xlim(t_lo, t_hi)
    inset.set_ylim(y_lo, y_hi)
    inset.tick_params(labelsize="x-small")
    inset.yaxis.get_offset_text().set_fontsize("x-small")
    inset.xaxis.get_offset_text().set_fontsize("x-small")
    full = np.ptp(first.q_ref[:, j])
    if full > 0 and y_hi > y_lo:
        inset.set_title(f"zoom \u00d7{full / (y_hi - y_lo):,.0f}", fontsize="x-small", pad=2)
    inset.grid(True, alpha=0.3)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")
    return inset


def figure10(
    results: Mapping[str, SimulationResult], *, case: str | None = None, zoom: bool = True
) -> Figure:
    """Trajectory tracking of each joint (paper Figure 10 (a)-(d)), with a zoom inset.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Runs of the controllers to compare, all on the same reference.
    case : str, optional
        The case the runs are for (``"top"``, ``"side"``); named in the title.
    zoom : bool
        Add to each panel an inset zooming in on the moment the controllers differ most
        (:func:`zoom_window`), the reference inside it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = _check(results)
    _check_case(case)
    fig, axes = _grid(n)
    first = next(iter(results.values()))
    for j in range(n):
        ax = axes[j]
        ax.plot(first.t, first.q_ref[:, j], color="k", lw=2.5, alpha=0.35, label="expected")
        for name, res in results.items():
            ax.plot(res.t, res.q[:, j], _STYLES.get(name, "-"), lw=1.2, label=name)
        ax.set_title(f"({'abcdefgh'[j]}) trajectory tracking for joint {j + 1}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("angular displacement (rad)")
        ax.grid(True, alpha=0.3)
        if zoom:
            _inset(ax, results, j)
    # opposite the inset: the other corner a monotone motion leaves empty
    rising = first.q_ref[-1, 0] >= first.q_ref[0, 0]
    axes[0].legend(loc="upper left" if rising else "lower left", fontsize="small")
    _title(fig, 10, "trajectory tracking", case)
    return fig


def figure11(results: Mapping[str, SimulationResult], *, case: str | None = None) -> Figure:
    """Angular displacement error of each joint (paper Figure 11 (a)-(d)).

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Runs of the controllers to compare, all on the same reference.
    case : str, optional
        The case the runs are for; named in the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = _check(results)
    _check_case(case)
    fig, axes = _grid(n)
    for j in range(n):
        ax = axes[j]
        for name, res in results.items():
            ax.plot(res.t, res.error[:, j], _STYLES.get(name, "-"), lw=1.2, label=name)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(f"({'abcdefgh'[j]}) angular displacement error for joint {j + 1}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("error (rad)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    _title(fig, 11, "angular displacement error", case)
    return fig


def _check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    if isinstance(formats, str) or not isinstance(formats, Sequence) or not formats:
        raise InputTypeError(f"formats must be a non-empty sequence of {FORMATS}, got {formats!r}")
    out = tuple(formats)
    for f in out:
        if f not in FORMATS:
            raise InputError(f"figure format must be one of {FORMATS}, got {f!r}")
    if len(set(out)) != len(out):
        raise InputError(f"duplicate figure formats in {list(out)}")
    return out


def figure_paths(
    directory: str | Path, *, case: str, formats: Sequence[str] = FORMATS
) -> list[Path]:
    """The files :func:`save_figures` writes: ``figure10_<case>.<ext>``, ``figure11_...``.

    Raises
    ------
    hedgedyn.errors.InputError
        On a bad case label or format.
    """
    if case is None:
        raise InputError("case is needed: it goes into the file names (figure10_<case>.png)")
    _check_case(case)
    out = Path(directory)
    return [out / f"figure{n}_{case}.{ext}" for n in (10, 11) for ext in _check_formats(formats)]


def save_figures(
    results: Mapping[str, SimulationResult],
    directory: str | Path,
    *,
    case: str,
    formats: Sequence[str] = FORMATS,
    dpi: int = 120,
) -> list[Path]:
    """Write Figures 10 and 11 of ``case`` into ``directory`` (created if needed).

    The files are ``figure10_<case>.<ext>`` and ``figure11_<case>.<ext>`` for each format
    (PNG, SVG and PDF by default), so the runs of another case never overwrite them; each is
    written atomically with the permissions of the umask (:mod:`hedgedyn._io`).

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Runs of the controllers to compare.
    directory : str or pathlib.Path
        Output folder.
    case : str
        The case of the runs (file names and titles).
    formats : sequence of str
        Any of :data:`FORMATS`.
    dpi : int
        Resolution of the PNG files.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    hedgedyn.errors.InputError
        On bad results, case or formats, or a folder that cannot be written (its path named).
    """
    paths = figure_paths(directory, case=case, formats=formats)
    _check(results)
    make_output_dir(directory, what="figures folder")
    # a fixed salt for the SVG element ids: the same runs give the same bytes
    import matplotlib as mpl

    with mpl.rc_context({"svg.hashsalt": "hedgedyn"}):
        return _write(results, paths, case, dpi)


def _write(
    results: Mapping[str, SimulationResult], paths: Sequence[Path], case: str, dpi: int
) -> list[Path]:
    makers = {10: figure10, 11: figure11}
    written = []
    for path in paths:
        number = int(path.name[len("figure") : path.name.index("_")])
        ext = path.suffix[1:]
        # a new figure per file: a file does not depend on which formats were drawn before
        fig = makers[number](results, case=case)
        written.append(
            atomic_write(
                path,
                lambda tmp, e=ext, fig=fig: fig.savefig(
                    tmp, format=e, dpi=dpi, metadata=_METADATA[e]
                ),
            )
        )
    return written
