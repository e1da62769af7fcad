"""Tests of the animations of a run (hedgedyn/simulation/animation.py).

Oracles: Pinocchio's placements of the packaged URDF's joints and tool frame at the run's
angles, interpolated here by hand between the samples around each frame's time; the frame-time
rule of the module docstring (floor(duration * fps / speed) + 1 frames, speed / fps apart);
Pillow reading every frame of the files written; the JSON the HTML view embeds.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest
from conftest import raises
from PIL import Image

import hedgedyn as hd
from hedgedyn.errors import MissingDependencyError
from hedgedyn.simulation import SimulationResult
from hedgedyn.simulation import animation as anim

TOL_M = 1e-9  # m: drawn positions against the kinematics of the run's angles


def _wide_result(t_final: float = 0.7, dt: float = 1e-3) -> SimulationResult:
    """A hand-made 4-joint run sweeping every joint through a wide range (no solver)."""
    t = np.arange(round(t_final / dt) + 1) * dt
    w = np.array([2.0, 3.0, 5.0, 7.0])
    q = np.column_stack([np.sin(wi * t + i) * (1.0 + 0.5 * i) for i, wi in enumerate(w)])
    q_ref = q + 0.01 * np.cos(9.0 * t)[:, None] * [1.0, -2.0, 3.0, -4.0]
    zeros = np.zeros_like(q)
    return SimulationResult(
        t=t, q=q, qd=zeros, q_ref=q_ref, qd_ref=zeros, u=zeros, x=np.hstack([q, zeros]),
        controller="test-law",
    )  # fmt: skip


@pytest.fixture(scope="module")
def wide() -> SimulationResult:
    return _wide_result()


@pytest.fixture(scope="module")
def run(arm) -> SimulationResult:
    """A short closed-loop run of the paper's PID on the top case."""
    ctrl = hd.paper.controller("PID", arm)
    res = hd.simulate(
        arm, ctrl, hd.paper.reference("top"), t_final=0.3, x0=hd.paper.initial_state("top", arm)
    )
    assert res.success
    return res


@pytest.fixture(scope="module")
def pin_model():
    model = pin.buildModelFromUrdf(str(hd.urdf_path()))
    return model, model.createData(), model.getFrameId("tool")


def _by_hand(t: np.ndarray, values: np.ndarray, time: float) -> np.ndarray:
    """Linear interpolation between the two samples around ``time``, written out."""
    i = min(int(np.searchsorted(t, time, side="right")) - 1, t.size - 2)
    s = (time - t[i]) / (t[i + 1] - t[i])
    return (1.0 - s) * values[i] + s * values[i + 1]


def _pinocchio_chain(pin_model, q: np.ndarray) -> np.ndarray:
    model, data, tool = pin_model
    pin.framesForwardKinematics(model, data, q)
    joints = [data.oMi[i].translation for i in range(1, 5)]
    return np.array([*joints, data.oMf[tool].translation])


# ---------------------------------------------------------------------------- geometry
@pytest.mark.parametrize(("fps", "speed"), [(30.0, 1.0), (7.0, 0.25), (10.0, 0.05)])
def test_drawn_joint_frames_and_tip_equal_pinocchio_at_each_frame_time(
    wide, pin_model, fps, speed
) -> None:
    af = anim.animation_frames(wide, fps=fps, speed=speed)
    assert af.points.shape == (af.n_frames, 5, 3) and af.points_ref.shape == af.points.shape
    for k, time in enumerate(af.t):
        q = _by_hand(wide.t, wide.q, time)
        q_ref = _by_hand(wide.t, wide.q_ref, time)
        np.testing.assert_allclose(
            af.points[k], _pinocchio_chain(pin_model, q), atol=TOL_M, rtol=0
        )
        np.testing.assert_allclose(
            af.points_ref[k], _pinocchio_chain(pin_model, q_ref), atol=TOL_M, rtol=0
        )
        np.testing.assert_allclose(af.error[k], q_ref - q, atol=1e-12, rtol=0)
    tip = np.linalg.norm(af.points[:, -1] - af.points_ref[:, -1], axis=1)
    np.testing.assert_allclose(af.tip_error, tip, rtol=0, atol=1e-15)
    assert af.tip_error.max() > 1e-3  # the ghost is apart from the arm: the check can fail


def test_ghost_of_a_closed_loop_run_is_the_reference_at_each_frame(run, pin_model) -> None:
    # fps 20 at speed 1: frames every 50 ms, on the samples of the 1 ms run
    af = anim.animation_frames(run, fps=20.0)
    q_ref = hd.paper.reference("top")(af.t)[0]
    for k in range(af.n_frames):
        np.testing.assert_allclose(
            af.points_ref[k], _pinocchio_chain(pin_model, q_ref[k]), atol=TOL_M, rtol=0
        )
        i = int(np.argmin(np.abs(run.t - af.t[k])))
        np.testing.assert_allclose(
            af.points[k], _pinocchio_chain(pin_model, run.q[i]), atol=TOL_M, rtol=0
        )


def test_the_drawn_artists_hold_the_frames_geometry(wide) -> None:
    af = anim.animation_frames(wide, fps=10.0)
    k = 3
    fig = anim.draw_frame(af, k, view=(30.0, 10.0), dpi=40)
    ax = fig.axes[0]
    by_label = {line.get_label(): np.array(line.get_data_3d()).T for line in ax.get_lines()}
    np.testing.assert_array_equal(by_label["run"], af.points[k])
    np.testing.assert_array_equal(by_label["reference"], af.points_ref[k])
    assert f"t = {af.t[k]:.3f} s" in " ".join(t.get_text() for t in fig.texts)
    assert (ax.elev, ax.azim) == (30.0, 10.0)


def test_open_loop_run_has_no_ghost(wide, tmp_path) -> None:
    res = dataclasses.replace(wide, q_ref=None, qd_ref=None, controller="")
    af = anim.animation_frames(res, fps=5.0)
    assert af.q_ref is None and af.points_ref is None and af.error is None and af.title
    assert res.animate(tmp_path / "open.png", fps=5.0, dpi=30).stat().st_size > 0
    af_no = anim.animation_frames(wide, fps=5.0, show_reference=False)
    assert af_no.points_ref is None


def test_a_failed_run_is_drawn_up_to_where_it_stopped_and_says_so(wide) -> None:
    kept = 301
    res = dataclasses.replace(
        wide,
        **{f: getattr(wide, f)[:kept] for f in ("t", "q", "qd", "q_ref", "qd_ref", "u", "x")},
        success=False,
        message="stopped",
    )
    af = anim.animation_frames(res, fps=10.0)
    assert af.n_frames == 4 and af.t[-1] == pytest.approx(0.3)
    assert af.title == "test-law (run failed at t = 0.300 s)"


# ---------------------------------------------------------------------------- frame times
@pytest.mark.parametrize(
    ("duration", "fps", "speed"),
    [(0.3, 10.0, 1.0), (0.7, 20.0, 1.0), (0.7, 24.0, 0.5), (0.7, 5.0, 3.0), (0.7, 12.5, 0.1)],
)
def test_frame_count_and_times_follow_fps_and_speed(duration, fps, speed) -> None:
    res = _wide_result(duration)
    af = anim.animation_frames(res, fps=fps, speed=speed)
    t1 = float(res.t[-1])
    n_expected = math.floor(round(t1 * fps / speed, 9)) + 1
    assert af.n_frames == n_expected
    np.testing.assert_allclose(np.diff(af.t), speed / fps, rtol=1e-12)
    assert af.t[0] == 0.0 and af.t[-1] <= t1
    assert t1 - af.t[-1] < speed / fps - 1e-12  # no further frame fits
    assert af.fps == fps and af.speed == speed


def test_a_whole_number_of_frame_steps_keeps_the_last_frame() -> None:
    # 0.3 * 10 is 2.9999999999999996 in floating point: still 4 frames, the last at 0.3 s
    times = anim.frame_times(0.0, 0.3, fps=10.0)
    assert times.size == 4 and times[-1] == pytest.approx(0.3, abs=1e-15)
    assert anim.frame_times(1.0, 1.0, fps=10.0).tolist() == [1.0]  # one sample: one frame


# ---------------------------------------------------------------------------- files
@pytest.mark.timeout(120)
def test_gif_of_a_run_opens_with_pillow_with_every_frame(run, tmp_path) -> None:
    path = run.animate(tmp_path / "pid.gif", fps=10.0, speed=0.5, dpi=40)
    assert path == tmp_path / "pid.gif"
    n = anim.animation_frames(run, fps=10.0, speed=0.5).n_frames
    assert n == math.floor(0.3 * 10.0 / 0.5 + 1e-9) + 1 == 7
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == n
        assert im.size == (round(4.8 * 40), round(3.6 * 40))
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            im.convert("RGB")  # decodes
            durations.append(im.info["duration"])
    assert durations == [100] * n  # 1 / fps, in ms
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically, no temporary left


def test_png_shows_the_chosen_time(wide, tmp_path) -> None:
    path = wide.animate(tmp_path / "at.png", time=0.25, fps=4.0, dpi=30)
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (144, 108)


def test_html_view_is_self_contained_and_embeds_the_frames(wide, tmp_path) -> None:
    path = wide.animate(tmp_path / "view.html", fps=10.0, view="side", time=0.4)
    text = path.read_text(encoding="utf-8")
    assert "http" not in text.lower()  # no URL at all, so nothing fetched
    assert not re.search(r"\b(src|href)\s*=", text, flags=re.IGNORECASE)
    assert "<canvas" in text and text.count("<script>") == 1
    data = json.loads(re.search(r"const D = (.*);\n", text).group(1))
    af = anim.animation_frames(wide, fps=10.0)
    np.testing.assert_allclose(data["p"], af.points, atol=1e-6, rtol=0)
    np.testing.assert_allclose(data["r"], af.points_ref, atol=1e-6, rtol=0)
    np.testing.assert_allclose(data["t"], af.t, atol=1e-9, rtol=0)
    np.testing.assert_allclose(data["e"], af.error * 1e3, atol=1e-4, rtol=0)
    assert f'value="{af.frame_at(0.4)}"' in text and "let elev = 0, azim = 0" in text


_DOM_STUB = """
const calls = {arc: 0, lineTo: 0, moveTo: 0};
const ctx = new Proxy({}, {
  get: (o, k) => (k in calls) ? (...a) => { calls[k]++; } : (k in o ? o[k] : () => {}),
  set: (o, k, v) => { o[k] = v; return true; }});
const el = () => ({width: 720, height: 480, value: 0, textContent: "",
                   getContext: () => ctx, addEventListener: () => {}});
const els = {};
const document = {getElementById: id => (els[id] = els[id] || el())};
const window = {addEventListener: () => {}};
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not on PATH")
def test_html_script_runs_and_reports_the_opening_frame(wide, tmp_path) -> None:
    # The page's own script, run by Node.js against a stub canvas: it draws the five points
    # of the chain and writes the opening frame's time and errors.
    af = anim.animation_frames(wide, fps=10.0)
    text = anim.html_view(af, start=4)
    script = re.search(r"<script>\n(.*)</script>", text, flags=re.DOTALL).group(1)
    js = tmp_path / "page.js"
    js.write_text(_DOM_STUB + script + "console.log(calls.arc, els.info.textContent);\n")
    out = subprocess.run(
        ["node", str(js)], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    assert out.startswith("5 ")  # one marker per joint frame and the tip
    assert f"t = {af.t[4]:.3f} s   frame 4 of {af.n_frames - 1}" in out
    assert f"q1 {af.error[4, 0] * 1e3:+.2f}" in out
    assert f"tip off by {af.tip_error[4] * 1e3:.2f} mm" in out


def test_html_title_cannot_close_the_script(wide) -> None:
    res = dataclasses.replace(wide, controller="</script><i>")
    text = anim.html_view(anim.animation_frames(res, fps=2.0))
    assert text.count("</script>") == 1 and "<i>" not in text
    assert "&lt;/script>&lt;i>" in text and '"title":"\\u003c/script>\\u003ci>"' in text


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not on PATH")
@pytest.mark.timeout(120)
def test_mp4_with_ffmpeg(wide, tmp_path) -> None:
    path = wide.animate(tmp_path / "run.mp4", fps=5.0, dpi=30)
    assert path.read_bytes()[4:8] == b"ftyp"  # an MP4 (ISO base media) file
    if shutil.which("ffprobe"):  # installed with ffmpeg: count the frames it decodes
        probe = ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0"]
        probe += ["-show_entries", "stream=nb_read_frames,r_frame_rate", "-of", "csv=p=0"]
        out = subprocess.run(
            [*probe, str(path)], capture_output=True, text=True, timeout=60, check=True
        ).stdout.strip()
        rate, frames = out.split(",")
        assert int(frames) == anim.animation_frames(wide, fps=5.0).n_frames == 4
        assert rate == "5/1"


def test_mp4_without_ffmpeg_says_so(wide, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(anim.shutil, "which", lambda name: None)
    with raises(MissingDependencyError, match=r"run\.mp4.*ffmpeg.*PATH"):
        wide.animate(tmp_path / "run.mp4")
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------- bad options
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"fps": 0.0}, ValueError, "fps.*0.0"),
        ({"fps": -5}, ValueError, "fps.*-5"),
        ({"fps": math.nan}, ValueError, "fps.*nan"),
        ({"fps": "10"}, TypeError, "fps.*'10'"),
        ({"speed": 0.0}, ValueError, "speed.*0.0"),
        ({"speed": -math.inf}, ValueError, "speed.*inf"),
        ({"fps": 1e6}, ValueError, "frames, more than"),
        ({"view": "bogus"}, ValueError, "view.*'bogus'"),
        ({"view": (1.0, math.nan)}, ValueError, "view"),
        ({"time": 5.0}, ValueError, "time.*5.0"),
        ({"time": "now"}, TypeError, "time.*'now'"),
        ({"dpi": 0}, ValueError, "dpi.*0"),
        ({"show_reference": "yes"}, TypeError, "show_reference.*'yes'"),
    ],
)
def test_bad_options_raise_naming_the_value(wide, tmp_path, kwargs, error, match) -> None:
    with raises(error, match=match):
        wide.animate(tmp_path / "bad.png", **kwargs)
    assert not list(tmp_path.iterdir())


def test_unknown_suffix_and_missing_folder_name_the_path(wide, tmp_path) -> None:
    with raises(ValueError, match=r"run\.avi.*'\.avi'.*\.gif, \.mp4, \.png, \.html"):
        wide.animate(tmp_path / "run.avi")
    with raises(ValueError, match="unknown suffix ''"):
        wide.animate(tmp_path / "run")
    missing = tmp_path / "no" / "such"
    with raises(ValueError, match=f"folder {re.escape(repr(str(missing)))} does not exist"):
        wide.animate(missing / "run.gif")


def test_bad_runs_and_frames(wide) -> None:
    three = dataclasses.replace(wide, q=wide.q[:, :3])
    with raises(ValueError, match="4 joints"):
        anim.animation_frames(three)
    with raises(ValueError, match=r"times must lie in the run.*\[2.0\]"):
        anim.animation_frames(wide, times=[0.1, 2.0])
    af = anim.animation_frames(wide, fps=2.0)
    with raises(ValueError, match="frame index in 0..1, got 2"):
        anim.draw_frame(af, 2)
    with raises(ValueError, match="start must be a frame index"):
        anim.html_view(af, start=-1)
