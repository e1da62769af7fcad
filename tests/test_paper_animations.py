"""Tests of Table 1's animations (hedgedyn/paper/animations.py).

Oracles: the file-name rule (animation_<case>_<controller>.<format>), Pillow reading the files
written, the frame count of hedgedyn.simulation.animation.frame_times.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import raises
from PIL import Image

from hedgedyn.errors import MissingDependencyError
from hedgedyn.paper import animations
from hedgedyn.simulation import SimulationResult
from hedgedyn.simulation import animation as anim


def _result(name: str, offset: float) -> SimulationResult:
    t = np.linspace(0.0, 0.2, 21)
    q_ref = np.column_stack([t, 2.1 + t, -2.1 - t, -1.1 + 0 * t])
    q = q_ref + offset
    z = np.zeros_like(q)
    return SimulationResult(
        t=t, q=q, qd=z, q_ref=q_ref, qd_ref=z, u=z, x=np.hstack([q, z]), controller=name
    )


@pytest.fixture(scope="module")
def runs() -> dict[str, SimulationResult]:
    return {"PID": _result("PID", 0.01), "ANFIS-PID": _result("ANFIS-PID", 0.002)}


def test_paths_are_named_by_case_and_controller(tmp_path) -> None:
    paths = animations.animation_paths(tmp_path, case="top", controllers=["PID", "FPID"])
    assert paths == {
        "PID": tmp_path / "animation_top_PID.gif",
        "FPID": tmp_path / "animation_top_FPID.gif",
    }
    html = animations.animation_paths("d", case="side", controllers=["ANFIS-PID"], fmt="html")
    assert html["ANFIS-PID"].name == "animation_side_ANFIS-PID.html"


@pytest.mark.timeout(120)
def test_save_animations_writes_one_gif_per_controller(runs, tmp_path) -> None:
    out = tmp_path / "anim"  # the one folder is created
    written = animations.save_animations(runs, out, case="top", fps=10.0)
    assert written == [out / "animation_top_PID.gif", out / "animation_top_ANFIS-PID.gif"]
    n = anim.frame_times(0.0, 0.2, fps=10.0).size
    assert n == 3
    for path in written:
        with Image.open(path) as im:
            assert im.format == "GIF" and im.n_frames == n
    html = animations.save_animations(runs, out, case="top", fmt="html", fps=10.0)
    assert all("http" not in p.read_text() for p in html)


def test_bad_names_formats_and_folders_are_refused_before_writing(runs, tmp_path) -> None:
    with raises(ValueError, match="case must be a short label.*'top case'"):
        animations.animation_paths(tmp_path, case="top case", controllers=["PID"])
    with raises(ValueError, match="controller name.*'a/b'"):
        animations.animation_paths(tmp_path, case="top", controllers=["a/b"])
    with raises(ValueError, match="animation format must be one of.*'avi'"):
        animations.check_animations(tmp_path, case="top", controllers=["PID"], fmt="avi")
    f = tmp_path / "a_file"
    f.write_text("x")
    with raises(ValueError, match=f"animations folder {str(f)!r}"):
        animations.save_animations(runs, f, case="top")
    with raises(TypeError, match="results must map"):
        animations.save_animations([runs["PID"]], tmp_path, case="top")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_mp4_without_ffmpeg_is_refused_by_the_check(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(anim.shutil, "which", lambda name: None)
    with raises(MissingDependencyError, match=r"animation_top_PID\.mp4.*ffmpeg"):
        animations.check_animations(tmp_path, case="top", controllers=["PID"], fmt="mp4")
