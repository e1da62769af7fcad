"""Animations of Table 1's runs: one file per controller, named by case and controller.

:func:`save_animations` writes ``animation_<case>_<controller>.<format>`` for each run of
:func:`hedgedyn.paper.table1.run_table1` (``hedgedyn table1 --animate DIR``), each through
:meth:`hedgedyn.simulation.SimulationResult.animate` (what a frame shows:
:mod:`hedgedyn.simulation.animation`). :func:`check_animations` checks the folder, the names
and the tools a format needs before any run starts.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Final

from hedgedyn._io import check_output_dir, make_output_dir
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.simulation.animation import require_ffmpeg
from hedgedyn.simulation.result import SimulationResult

__all__ = ["ANIMATION_FORMATS", "animation_paths", "check_animations", "save_animations"]

#: The formats :func:`save_animations` writes (see :mod:`hedgedyn.simulation.animation`).
ANIMATION_FORMATS: Final[tuple[str, ...]] = ("gif", "mp4", "html")
_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def _label(value: object, what: str) -> str:
    if not isinstance(value, str) or not _LABEL.fullmatch(value):
        raise InputError(
            f"{what} must be a short label of letters, digits, '_', '.' or '-' (it goes into "
            f"file names), got {value!r}"
        )
    return value


def animation_paths(
    directory: str | Path, *, case: str, controllers: Iterable[str], fmt: str = "gif"
) -> dict[str, Path]:
    """The file of each controller: ``<directory>/animation_<case>_<controller>.<fmt>``.

    Raises
    ------
    hedgedyn.errors.InputError
        On a case or controller name that cannot go into a file name, or an unknown format.
    """
    if fmt not in ANIMATION_FORMATS:
        raise InputError(f"animation format must be one of {ANIMATION_FORMATS}, got {fmt!r}")
    _label(case, "case")
    out = Path(directory)
    return {
        name: out / f"animation_{case}_{_label(name, 'controller name')}.{fmt}"
        for name in controllers
    }


def check_animations(
    directory: str | Path, *, case: str, controllers: Iterable[str], fmt: str = "gif"
) -> dict[str, Path]:
    """Check, before any run, that :func:`save_animations` can write its files; return them.

    Raises
    ------
    hedgedyn.errors.InputError
        On a bad name or format, or a folder that cannot be written (its path named).
    hedgedyn.errors.MissingDependencyError
        For ``fmt="mp4"`` without ``ffmpeg`` on ``PATH``.
    """
    paths = animation_paths(directory, case=case, controllers=controllers, fmt=fmt)
    check_output_dir(directory, what="animations folder")
    if fmt == "mp4" and paths:
        require_ffmpeg(next(iter(paths.values())))
    return paths


def save_animations(
    results: Mapping[str, SimulationResult],
    directory: str | Path,
    *,
    case: str,
    fmt: str = "gif",
    fps: float = 20.0,
    speed: float = 1.0,
    dpi: float = 100.0,
) -> list[Path]:
    """Write one animation per controller into ``directory`` (created if needed).

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Runs by controller name (e.g. ``run_table1(...).runs``).
    directory : str or pathlib.Path
        Output folder.
    case : str
        The runs' case (it goes into the file names).
    fmt : {"gif", "mp4", "html"}
        What to write (:mod:`hedgedyn.simulation.animation`).
    fps, speed : float
        Frames per second of playback, seconds of the run per second of playback.
    dpi : float
        Resolution of a GIF or MP4 (dots per inch of a 4.8 x 3.6 inch frame).

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of ``results``.

    Raises
    ------
    hedgedyn.errors.InputError
        On bad results, names, format or options, or a folder that cannot be written.
    hedgedyn.errors.MissingDependencyError
        For ``"mp4"`` without ``ffmpeg`` on ``PATH``.
    """
    if not isinstance(results, Mapping) or not all(
        isinstance(r, SimulationResult) for r in results.values()
    ):
        raise InputTypeError(
            f"results must map controller names to SimulationResult, got {type(results).__name__}"
        )
    paths = check_animations(directory, case=case, controllers=results, fmt=fmt)
    make_output_dir(directory, what="animations folder")
    return [
        results[name].animate(path, fps=fps, speed=speed, show_reference=True, dpi=dpi)
        for name, path in paths.items()
    ]
