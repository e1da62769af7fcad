"""See the arm move: animations and an interactive 3-D view of a run.

:meth:`SimulationResult.animate <hedgedyn.simulation.SimulationResult.animate>` calls
:func:`animate`, which writes, by the file's suffix:

- ``.gif``: an animation (Pillow), always available;
- ``.mp4``: the same animation as H.264 video, through ``ffmpeg`` (it must be on ``PATH``;
  without it a :class:`~hedgedyn.errors.MissingDependencyError` says so);
- ``.png``: one frame, at a chosen time;
- ``.html``: a self-contained interactive 3-D view (a canvas drawn by JavaScript embedded in
  the page, no external script, style sheet or URL: it opens offline), with a slider that
  scrubs through the run, a play button and drag-to-rotate.

Each frame draws the arm as the chain of its joint frames
(:func:`hedgedyn.kinematics.joint_frames`): the foot of joint 1, the joint-2, joint-3 and
joint-4 axes, and the tool point, the tip of the trimming head (its last link, drawn
thicker). The reference pose at the same time is drawn as a grey ghost, the tool tip's path so
far as a trail, and the frame carries the time, each joint's tracking error ``q_ref - q``
(mrad) and the tip's distance from the reference's tip (mm).

What is drawn is computed first, as arrays (:func:`animation_frames`, an
:class:`AnimationFrames`), then drawn, so the geometry of every frame can be inspected and
checked against the kinematics without reading an image.

Frame times
-----------
A run from :math:`t_0` to :math:`t_1` shown at ``fps`` frames per second of playback and
``speed`` seconds of the run per second of playback has

.. math::

    F = \\lfloor (t_1 - t_0)\\,\\mathit{fps} / \\mathit{speed} \\rfloor + 1

frames, frame :math:`k` at :math:`t_0 + k\\,\\mathit{speed}/\\mathit{fps}` (the floor is
taken with a relative allowance of :math:`10^{-9}`, so that a duration that is a whole number
of frame steps keeps its last frame despite rounding); the playback lasts
:math:`(F - 1)/\\mathit{fps}` s, plus the last frame's own :math:`1/\\mathit{fps}`. The joint
angles at a frame's time are interpolated linearly between the run's samples (exact at a
sample). A GIF stores each frame's duration in hundredths of a second, so its playback rate
is :math:`100/\\mathrm{round}(100/\\mathit{fps})` frames per second.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Final, cast

import numpy as np
from numpy.typing import NDArray

from hedgedyn._io import atomic_write, write_text
from hedgedyn.errors import InputError, InputTypeError, MissingDependencyError
from hedgedyn.kinematics import joint_frames

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from hedgedyn.simulation.result import SimulationResult

__all__ = [
    "MAX_FRAMES",
    "SUFFIXES",
    "VIEWS",
    "AnimationFrames",
    "animate",
    "animation_frames",
    "draw_frame",
    "frame_times",
    "html_data",
    "html_view",
    "require_ffmpeg",
]

#: The file types :func:`animate` writes, by suffix.
SUFFIXES: Final[tuple[str, ...]] = (".gif", ".mp4", ".png", ".html")
#: Named camera views, as (elevation, azimuth) in degrees (matplotlib's ``view_init``).
VIEWS: Final[dict[str, tuple[float, float]]] = {
    "iso": (25.0, -60.0),
    "front": (0.0, -90.0),
    "side": (0.0, 0.0),
    "top": (90.0, -90.0),
}
#: Most frames one animation may have (a guard against a mistyped ``fps`` or ``speed``).
MAX_FRAMES: Final[int] = 20_000
_FLOOR_ALLOWANCE: Final[float] = 1e-9
_N_JOINTS: Final[int] = 4
_SIZE_INCHES: Final[tuple[float, float]] = (4.8, 3.6)
_ARM, _HEAD, _GHOST = "#1f5fa8", "#d2691e", "0.55"


def _positive(value: object, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{name} must be a positive number ({unit}), got {value!r}")
    out = float(value)
    if not (math.isfinite(out) and out > 0.0):
        raise InputError(f"{name} must be a positive finite number ({unit}), got {value!r}")
    return out


def _view(view: str | Sequence[float]) -> tuple[float, float]:
    if isinstance(view, str):
        if view not in VIEWS:
            raise InputError(
                f"view must be one of {sorted(VIEWS)} or (elevation, azimuth) in "
                f"degrees, got {view!r}"
            )
        return VIEWS[view]
    try:
        elev, azim = (float(v) for v in view)
    except (TypeError, ValueError):
        raise InputError(
            f"view must be one of {sorted(VIEWS)} or (elevation, azimuth) in degrees, got {view!r}"
        ) from None
    if not (math.isfinite(elev) and math.isfinite(azim)):
        raise InputError(f"view angles must be finite (degrees), got {view!r}")
    return elev, azim


def frame_times(t0: float, t1: float, *, fps: float, speed: float = 1.0) -> NDArray[np.float64]:
    """The run times of the frames of an animation from ``t0`` to ``t1`` (module docstring).

    Parameters
    ----------
    t0, t1 : float
        First and last time of the run (s), ``t1 >= t0``.
    fps : float
        Frames per second of playback, > 0.
    speed : float
        Seconds of the run per second of playback, > 0 (2: twice as fast as real time).

    Returns
    -------
    numpy.ndarray, shape (F,)
        :math:`t_0 + k\\,\\mathit{speed}/\\mathit{fps}`, :math:`k = 0 \\dots F-1`.

    Raises
    ------
    hedgedyn.errors.InputError
        If ``fps`` or ``speed`` is not positive, ``t1 < t0``, or there would be more than
        :data:`MAX_FRAMES` frames.
    """
    fps = _positive(fps, "fps", "frames per second of playback")
    speed = _positive(speed, "speed", "seconds of the run per second of playback")
    t0, t1 = float(t0), float(t1)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0):
        raise InputError(f"the run's times must be finite and increasing, got {t0!r} to {t1!r}")
    steps = (t1 - t0) * fps / speed
    n = math.floor(steps * (1.0 + _FLOOR_ALLOWANCE)) + 1
    if n > MAX_FRAMES:
        raise InputError(
            f"{t1 - t0:g} s of run at fps={fps:g} and speed={speed:g} make {n} frames, more "
            f"than {MAX_FRAMES}: lower fps or raise speed"
        )
    return np.minimum(t0 + np.arange(n) * (speed / fps), t1)


@dataclass(frozen=True, slots=True, eq=False)
class AnimationFrames:
    """What each frame of an animation draws, as arrays (F frames).

    Attributes
    ----------
    t : numpy.ndarray, shape (F,)
        Run time of each frame (s).
    q : numpy.ndarray, shape (F, 4)
        Joint angles drawn (rad): the run's, interpolated linearly at ``t``.
    q_ref : numpy.ndarray, shape (F, 4), or None
        Reference angles of the ghost (rad); None without a ghost.
    frames : numpy.ndarray, shape (F, 5, 4, 4)
        The joint frames and the tool frame of ``q`` (:func:`hedgedyn.kinematics.joint_frames`).
    frames_ref : numpy.ndarray, shape (F, 5, 4, 4), or None
        The same for ``q_ref``.
    fps : float
        Frames per second of playback.
    speed : float
        Seconds of the run per second of playback.
    title : str
        What the frames are labelled with: the controller's name, and the time a failed run
        stopped at.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    q_ref: NDArray[np.float64] | None
    frames: NDArray[np.float64]
    frames_ref: NDArray[np.float64] | None
    fps: float
    speed: float
    title: str = ""

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.t.size)

    @property
    def points(self) -> NDArray[np.float64]:
        """The drawn chain (m), shape (F, 5, 3): the origins of the four joint frames, then
        the tool tip."""
        return self.frames[..., :3, 3]

    @property
    def points_ref(self) -> NDArray[np.float64] | None:
        """The ghost's chain (m), shape (F, 5, 3), or None."""
        return None if self.frames_ref is None else self.frames_ref[..., :3, 3]

    @property
    def error(self) -> NDArray[np.float64] | None:
        """Tracking error ``q_ref - q`` at each frame (rad), shape (F, 4), or None."""
        return None if self.q_ref is None else self.q_ref - self.q

    @property
    def tip_error(self) -> NDArray[np.float64] | None:
        """Distance of the tool tip from the reference's tip (m), shape (F,), or None."""
        ref = self.points_ref
        return None if ref is None else np.linalg.norm(self.points[:, -1] - ref[:, -1], axis=1)

    def frame_at(self, time: float) -> int:
        """Index of the frame nearest ``time`` (s)."""
        return int(np.argmin(np.abs(self.t - float(time))))

    def bounds(self) -> NDArray[np.float64]:
        """Lower and upper corner (m) of a box holding every drawn point, shape (2, 3)."""
        pts = self.points.reshape(-1, 3)
        if self.points_ref is not None:
            pts = np.vstack([pts, self.points_ref.reshape(-1, 3)])
        return np.vstack([pts.min(axis=0), pts.max(axis=0)])


def _check_result(result: SimulationResult) -> None:
    t = np.asarray(result.t)
    if t.ndim != 1 or t.size == 0:
        raise InputError(f"the run has no samples to animate (t has shape {t.shape})")
    if result.q.shape != (t.size, _N_JOINTS):
        raise InputError(
            f"the arm drawn has {_N_JOINTS} joints: q must have shape ({t.size}, {_N_JOINTS}), "
            f"got {result.q.shape}"
        )


def _at(t: NDArray[np.float64], values: NDArray[np.float64], times: NDArray[np.float64]):
    return np.column_stack([np.interp(times, t, values[:, j]) for j in range(values.shape[1])])


def animation_frames(
    result: SimulationResult,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    show_reference: bool = True,
    times: Sequence[float] | NDArray[np.float64] | None = None,
) -> AnimationFrames:
    """The geometry of every frame of an animation of ``result`` (see the module docstring).

    Parameters
    ----------
    result : SimulationResult
        The run (4 joints).
    fps : float
        Frames per second of playback, > 0.
    speed : float
        Seconds of the run per second of playback, > 0.
    show_reference : bool
        Carry the reference pose (the ghost); ignored for an open-loop run, which has none.
    times : array_like, optional
        Explicit frame times (s) inside the run, instead of those of ``fps`` and ``speed``.

    Returns
    -------
    AnimationFrames

    Raises
    ------
    hedgedyn.errors.InputError
        On a bad ``fps``, ``speed`` or ``times``, or a run that is not of a 4-joint arm.
    """
    _check_result(result)
    t = np.asarray(result.t, dtype=np.float64)
    fps = _positive(fps, "fps", "frames per second of playback")
    speed = _positive(speed, "speed", "seconds of the run per second of playback")
    if times is None:
        tf = frame_times(float(t[0]), float(t[-1]), fps=fps, speed=speed)
    else:
        tf = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if tf.ndim != 1 or tf.size == 0:
            raise InputError(f"times must be a non-empty 1-D sequence (s), got shape {tf.shape}")
        outside = tf[~((tf >= t[0]) & (tf <= t[-1]))]
        if outside.size:
            raise InputError(
                f"times must lie in the run, [{t[0]:g}, {t[-1]:g}] s, got {outside.tolist()}"
            )
    q = _at(t, np.asarray(result.q, dtype=np.float64), tf)
    q_ref = None
    if show_reference and result.q_ref is not None:
        q_ref = _at(t, np.asarray(result.q_ref, dtype=np.float64), tf)
    return AnimationFrames(
        t=tf,
        q=q,
        q_ref=q_ref,
        frames=joint_frames(q),
        frames_ref=None if q_ref is None else joint_frames(q_ref),
        fps=fps,
        speed=speed,
        title=(result.controller or "open loop")
        + ("" if result.success else f" (run failed at t = {float(t[-1]):.3f} s)"),
    )


# ---------------------------------------------------------------------------- drawing
class _Drawing:
    """One figure whose artists are moved from frame to frame."""

    def __init__(self, af: AnimationFrames, view: tuple[float, float], dpi: float) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.af = af
        self.fig = Figure(figsize=_SIZE_INCHES, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.0, 0.0, 1.0, 0.86), projection="3d")
        lo, hi = af.bounds()
        lo[2] = min(lo[2], 0.0)
        # every axis at least half as long as the longest: a planar motion stays readable
        half = np.maximum((hi - lo) / 2, 0.25 * np.max(hi - lo)) + 0.15
        mid = (lo + hi) / 2
        lo, hi = mid - half, mid + half
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo))
        ax.view_init(*view)
        ax.set_xlabel("x (m)", fontsize=7, labelpad=-6)
        ax.set_ylabel("y (m)", fontsize=7, labelpad=-6)
        ax.set_zlabel("z (m)", fontsize=7, labelpad=-6)
        ax.tick_params(labelsize=6, pad=-2)
        ax.locator_params(nbins=4)
        ax.plot([lo[0], hi[0]], [0, 0], [0, 0], color="0.85", lw=0.6)
        ax.plot([0, 0], [lo[1], hi[1]], [0, 0], color="0.85", lw=0.6)
        self.ghost = self.ghost_head = self.ghost_path = None
        if af.points_ref is not None:
            tip = af.points_ref[:, -1]
            (self.ghost_path,) = ax.plot(*tip.T, color=_GHOST, lw=0.6, ls=":")
            (self.ghost,) = ax.plot([], [], [], color=_GHOST, lw=4, alpha=0.45, label="reference")
            (self.ghost_head,) = ax.plot([], [], [], color=_GHOST, lw=6, alpha=0.45)
        (self.trail,) = ax.plot([], [], [], color=_HEAD, lw=0.8)
        (self.arm,) = ax.plot(
            [], [], [], color=_ARM, lw=2.5, marker="o", ms=3.5, mfc="w", label="run"
        )
        (self.head,) = ax.plot([], [], [], color=_HEAD, lw=4.5, solid_capstyle="round")
        ax.legend(loc="upper right", fontsize=6, frameon=False)
        self.heading = self.fig.text(0.02, 0.955, "", fontsize=8, weight="bold", va="center")
        self.errors = self.fig.text(0.02, 0.895, "", fontsize=6.5, va="center", family="monospace")
        self.ax = ax

    def update(self, k: int) -> None:
        af = self.af
        p = af.points[k]
        self.arm.set_data_3d(p[:, 0], p[:, 1], p[:, 2])
        self.head.set_data_3d(p[-2:, 0], p[-2:, 1], p[-2:, 2])
        trail = af.points[: k + 1, -1]
        self.trail.set_data_3d(trail[:, 0], trail[:, 1], trail[:, 2])
        self.heading.set_text(f"{af.title}   t = {af.t[k]:.3f} s")
        if af.points_ref is not None and self.ghost is not None and self.ghost_head is not None:
            g = af.points_ref[k]
            self.ghost.set_data_3d(g[:, 0], g[:, 1], g[:, 2])
            self.ghost_head.set_data_3d(g[-2:, 0], g[-2:, 1], g[-2:, 2])
            err = af.error[k] * 1e3  # type: ignore[index]
            tip = af.tip_error[k] * 1e3  # type: ignore[index]
            self.errors.set_text(
                "error (mrad) "
                + " ".join(f"q{j + 1} {e:+.2f}" for j, e in enumerate(err))
                + f"\ntip off by {tip:.2f} mm"
            )

    def rgb(self, k: int) -> NDArray[np.uint8]:
        self.update(k)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def draw_frame(
    af: AnimationFrames,
    k: int,
    *,
    view: str | Sequence[float] = "iso",
    dpi: float = 100.0,
) -> Figure:
    """Frame ``k`` of ``af`` as a matplotlib Figure (no pyplot state), e.g. to save or embed.

    Parameters
    ----------
    af : AnimationFrames
        From :func:`animation_frames`.
    k : int
        Frame index, ``0 <= k < af.n_frames``.
    view : str or (float, float)
        A name of :data:`VIEWS` or (elevation, azimuth) in degrees.
    dpi : float
        Resolution (dots per inch of a 4.8 x 3.6 inch figure).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(af, AnimationFrames):
        raise InputTypeError(f"af must be AnimationFrames, got {type(af).__name__}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < af.n_frames:
        raise InputError(f"k must be a frame index in 0..{af.n_frames - 1}, got {k!r}")
    drawing = _Drawing(af, _view(view), _positive(dpi, "dpi", "dots per inch"))
    drawing.update(int(k))
    return drawing.fig


# ---------------------------------------------------------------------------- writers
def _write_gif(tmp: Path, drawing: _Drawing) -> None:
    from PIL import Image

    images = [
        Image.fromarray(drawing.rgb(k)).quantize(colors=64, dither=Image.Dither.NONE)
        for k in range(drawing.af.n_frames)
    ]
    images[0].save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(10, round(1000.0 / drawing.af.fps, -1)),
        loop=0,
        optimize=False,
    )


def require_ffmpeg(path: str | os.PathLike[str]) -> str:
    """The ``ffmpeg`` program on ``PATH`` that writes the MP4 file ``path``.

    Raises
    ------
    hedgedyn.errors.MissingDependencyError
        If there is none (the message names ``path`` and what to do).
    """
    exe = shutil.which("ffmpeg")
    if exe is None:
        raise MissingDependencyError(
            f"writing {str(Path(path))!r} (MP4) needs the ffmpeg program on PATH, and there is "
            "none: install ffmpeg (e.g. 'apt-get install ffmpeg' or 'conda install ffmpeg'), or "
            "write a .gif instead"
        )
    return exe


def _write_mp4(tmp: Path, drawing: _Drawing, exe: str) -> None:
    first = drawing.rgb(0)
    h, w = first.shape[:2]
    cmd = [
        exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
        "-s", f"{w}x{h}", "-r", f"{drawing.af.fps:.12g}", "-i", "-",
        "-an", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-vcodec", "libx264",
        "-pix_fmt", "yuv420p", "-f", "mp4", str(tmp),
    ]  # fmt: skip
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=log)
        stdin = cast(IO[bytes], proc.stdin)
        try:
            stdin.write(first.tobytes())
            for k in range(1, drawing.af.n_frames):
                stdin.write(drawing.rgb(k).tobytes())
        except BrokenPipeError:
            pass  # ffmpeg stopped: its message follows
        finally:
            with contextlib.suppress(BrokenPipeError):
                stdin.close()
            code = proc.wait()
        log.seek(0)
        err = log.read().decode(errors="replace").strip()
    if code != 0:
        raise OSError(f"ffmpeg failed (exit status {code}): {err or 'no message'}")


def _write_png(tmp: Path, drawing: _Drawing, k: int) -> None:
    drawing.update(k)
    drawing.fig.savefig(tmp, format="png", dpi=drawing.fig.dpi)


def animate(
    result: SimulationResult,
    path: str | os.PathLike[str],
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    show_reference: bool = True,
    view: str | Sequence[float] = "iso",
    time: float | None = None,
    dpi: float = 100.0,
) -> Path:
    """Write an animation (``.gif``, ``.mp4``), a frame (``.png``) or a 3-D view (``.html``).

    See the module docstring for what each frame shows and the frame times.

    Parameters
    ----------
    result : SimulationResult
        The run to show (a 4-joint arm).
    path : str or os.PathLike
        The file; its suffix picks the kind (:data:`SUFFIXES`). Its folder must exist.
    fps : float
        Frames per second of playback, > 0.
    speed : float
        Seconds of the run per second of playback, > 0 (0.5: slow motion).
    show_reference : bool
        Draw the reference pose as a ghost (and the errors); ignored for an open-loop run.
    view : str or (float, float)
        Camera: a name of :data:`VIEWS` or (elevation, azimuth) in degrees; the HTML view's
        initial camera.
    time : float, optional
        The run time (s) a ``.png`` shows and the ``.html`` view opens at (the nearest frame);
        by default the frame where the tool tip is farthest from the reference's (the last
        frame without a reference). Ignored by ``.gif`` and ``.mp4``.
    dpi : float
        Resolution of the raster outputs (dots per inch of a 4.8 x 3.6 inch figure).

    Returns
    -------
    pathlib.Path
        The file written (atomically, :mod:`hedgedyn._io`).

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown suffix, a missing folder, a bad ``fps``, ``speed``, ``view``, ``time``
        or ``dpi`` (the value named).
    hedgedyn.errors.MissingDependencyError
        For ``.mp4`` without ``ffmpeg`` on ``PATH``.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(
            f"animation file {str(target)!r}: unknown suffix {target.suffix!r}, expected one "
            f"of {', '.join(SUFFIXES)}"
        )
    if not target.parent.is_dir():
        raise InputError(
            f"animation file {str(target)!r}: folder {str(target.parent)!r} does not exist"
        )
    cam = _view(view)
    dpi = _positive(dpi, "dpi", "dots per inch")
    if not isinstance(show_reference, (bool, np.bool_)):
        raise InputTypeError(f"show_reference must be True or False, got {show_reference!r}")
    exe = require_ffmpeg(target) if suffix == ".mp4" else ""
    af = animation_frames(result, fps=fps, speed=speed, show_reference=show_reference)
    k = _chosen_frame(af, time)
    if suffix == ".png":
        af = animation_frames(
            result, fps=fps, speed=speed, show_reference=show_reference, times=[af.t[k]]
        )
        k = 0
    if suffix == ".html":
        return write_text(target, html_view(af, view=cam, start=k))
    drawing = _Drawing(af, cam, dpi)
    if suffix == ".gif":
        return atomic_write(target, lambda tmp: _write_gif(tmp, drawing))
    if suffix == ".mp4":
        return atomic_write(target, lambda tmp: _write_mp4(tmp, drawing, exe))
    return atomic_write(target, lambda tmp: _write_png(tmp, drawing, k))


def _chosen_frame(af: AnimationFrames, time: float | None) -> int:
    if time is None:
        tip = af.tip_error
        return af.n_frames - 1 if tip is None else int(np.argmax(tip))
    if isinstance(time, bool) or not isinstance(time, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"time must be a number (s), got {time!r}")
    if not af.t[0] <= float(time) <= af.t[-1]:
        raise InputError(f"time must lie in the run, [{af.t[0]:g}, {af.t[-1]:g}] s, got {time!r}")
    return af.frame_at(float(time))


# ---------------------------------------------------------------------------- HTML view
def html_data(af: AnimationFrames) -> dict[str, Any]:
    """The data the HTML view embeds (positions rounded to 1e-6 m, errors in mrad)."""
    ref = af.points_ref
    return {
        "title": af.title,
        "fps": af.fps,
        "t": np.round(af.t, 9).tolist(),
        "p": np.round(af.points, 6).tolist(),
        "r": None if ref is None else np.round(ref, 6).tolist(),
        "e": None if af.error is None else np.round(af.error * 1e3, 4).tolist(),
        "tip": None if af.tip_error is None else np.round(af.tip_error * 1e3, 4).tolist(),
        "bounds": np.round(af.bounds(), 6).tolist(),
    }


def html_view(af: AnimationFrames, *, view: str | Sequence[float] = "iso", start: int = 0) -> str:
    """A self-contained HTML page: the arm of ``af`` in 3-D, with a slider over its frames.

    The page holds its data and its JavaScript (a canvas drawing, no library): it needs no
    network. Drag to rotate, scroll to zoom, the slider or the arrow keys step through the
    frames, the button plays them at ``af.fps`` (``af.speed`` times real time).

    Parameters
    ----------
    af : AnimationFrames
        From :func:`animation_frames`.
    view : str or (float, float)
        Initial camera (see :func:`animate`).
    start : int
        The frame shown first.

    Returns
    -------
    str
        The HTML text.
    """
    elev, azim = _view(view)
    if not 0 <= int(start) < af.n_frames:
        raise InputError(f"start must be a frame index in 0..{af.n_frames - 1}, got {start!r}")
    data = json.dumps(html_data(af), separators=(",", ":"), allow_nan=False)
    data = data.replace("<", "\\u003c")  # nothing in the data can close the script element
    title = af.title.replace("&", "&amp;").replace("<", "&lt;")
    return (
        _HTML.replace("__TITLE__", title)
        .replace("__DATA__", data)
        .replace("__ELEV__", f"{elev:.6g}")
        .replace("__AZIM__", f"{azim:.6g}")
        .replace("__START__", str(int(start)))
        .replace("__LAST__", str(af.n_frames - 1))
    )


_HTML = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>hedgedyn: __TITLE__</title>
<style>
body{font:13px sans-serif;margin:12px;color:rgb(34,34,34)}
canvas{border:1px solid #ccc;cursor:grab;display:block}
#bar{margin:6px 0;display:flex;gap:8px;align-items:center;width:720px}
#slider{flex:1}
#info{font-family:monospace;white-space:pre}
</style></head>
<body>
<div><b>__TITLE__</b>: drag to rotate, scroll to zoom, slider or arrow keys to scrub</div>
<canvas id="view" width="720" height="480"></canvas>
<div id="bar"><button id="play">play</button>
<input id="slider" type="range" min="0" max="__LAST__" value="__START__" step="1"></div>
<div id="info"></div>
<script>
"use strict";
const D = __DATA__;
let elev = __ELEV__, azim = __AZIM__, zoom = 1, k = __START__, timer = null;
const cv = document.getElementById("view"), g = cv.getContext("2d");
const slider = document.getElementById("slider"), info = document.getElementById("info");
const lo = D.bounds[0], hi = D.bounds[1];
lo[2] = Math.min(lo[2], 0);
const c = [0, 1, 2].map(i => (lo[i] + hi[i]) / 2);
const span = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) + 0.3;
function proj(p) {
  const a = azim * Math.PI / 180, e = elev * Math.PI / 180;
  const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
  const u = -Math.sin(a) * x + Math.cos(a) * y;
  const v = -Math.sin(e) * Math.cos(a) * x - Math.sin(e) * Math.sin(a) * y + Math.cos(e) * z;
  const s = zoom * 0.9 * Math.min(cv.width, cv.height) / span;
  return [cv.width / 2 + s * u, cv.height / 2 - s * v];
}
function line(pts, color, width, dash) {
  g.strokeStyle = color; g.lineWidth = width; g.setLineDash(dash || []);
  g.beginPath();
  pts.forEach((p, i) => {
    const q = proj(p);
    if (i) g.lineTo(q[0], q[1]); else g.moveTo(q[0], q[1]);
  });
  g.stroke(); g.setLineDash([]);
}
function draw() {
  g.clearRect(0, 0, cv.width, cv.height);
  line([[lo[0], 0, 0], [hi[0], 0, 0]], "#ddd", 1);
  line([[0, lo[1], 0], [0, hi[1], 0]], "#ddd", 1);
  line([[0, 0, 0], [0, 0, 0.3]], "#ddd", 1);
  if (D.r) {
    line(D.r.map(f => f[4]), "#aaa", 1, [2, 3]);
    line(D.r[k], "rgba(140,140,140,0.5)", 7);
    line(D.r[k].slice(3), "rgba(140,140,140,0.5)", 10);
  }
  line(D.p.slice(0, k + 1).map(f => f[4]), "#d2691e", 1.2);
  line(D.p[k], "#1f5fa8", 3.5);
  line(D.p[k].slice(3), "#d2691e", 6);
  D.p[k].forEach(p => {
    const q = proj(p);
    g.fillStyle = "#fff"; g.strokeStyle = "#1f5fa8"; g.lineWidth = 1.5;
    g.beginPath(); g.arc(q[0], q[1], 4, 0, 2 * Math.PI); g.fill(); g.stroke();
  });
  let s = "t = " + D.t[k].toFixed(3) + " s   frame " + k + " of " + (D.t.length - 1);
  if (D.e) {
    s += "\\nerror (mrad)  " + D.e[k].map((e, j) => "q" + (j + 1) + " " +
      (e >= 0 ? "+" : "") + e.toFixed(2)).join("  ");
    s += "\\ntip off by " + D.tip[k].toFixed(2) + " mm";
  }
  const tip = D.p[k][4].map(x => x.toFixed(3)).join(", ");
  info.textContent = s + "\\ntip at (" + tip + ") m   view: elevation " + elev.toFixed(0) +
    " deg, azimuth " + azim.toFixed(0) + " deg";
  slider.value = k;
}
slider.addEventListener("input", () => { k = +slider.value; draw(); });
document.getElementById("play").addEventListener("click", ev => {
  if (timer) { clearInterval(timer); timer = null; ev.target.textContent = "play"; return; }
  if (k >= D.t.length - 1) k = 0;
  ev.target.textContent = "pause";
  timer = setInterval(() => { if (k < D.t.length - 1) { k++; draw(); }
    else { clearInterval(timer); timer = null; ev.target.textContent = "play"; } }, 1000 / D.fps);
});
let drag = null;
cv.addEventListener("mousedown", ev => { drag = [ev.clientX, ev.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", ev => {
  if (!drag) return;
  azim -= (ev.clientX - drag[0]) * 0.5;
  elev = Math.max(-90, Math.min(90, elev + (ev.clientY - drag[1]) * 0.5));
  drag = [ev.clientX, ev.clientY]; draw();
});
cv.addEventListener("wheel", ev => { ev.preventDefault();
  zoom *= Math.exp(-ev.deltaY * 0.001); draw(); }, {passive: false});
window.addEventListener("keydown", ev => {
  if (ev.key === "ArrowRight") k = Math.min(D.t.length - 1, k + 1);
  else if (ev.key === "ArrowLeft") k = Math.max(0, k - 1);
  else return;
  draw();
});
draw();
</script>
</body></html>
"""
