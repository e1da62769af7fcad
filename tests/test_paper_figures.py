"""Tests of hedgedyn/paper/figures.py (Figures 10 and 11).

Oracles: hand-made results whose curves are known (ramps with constant offsets), the file
formats' published signatures (PNG: ``\\x89PNG\\r\\n\\x1a\\n``, PNG spec section 5.2; PDF:
``%PDF-``, ISO 32000-1 section 7.5.2; SVG: an XML document whose root is ``svg`` in the
``http://www.w3.org/2000/svg`` namespace, SVG 1.1 section 5.1) and matplotlib's own
transforms (how far apart two curves are on the drawn axes).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import raises

from hedgedyn.paper.figures import FORMATS, figure10, figure11, save_figures, zoom_window
from hedgedyn.simulation import SimulationResult


def _result(offset: float) -> SimulationResult:
    t = np.linspace(0, 1, 11)
    ref = np.column_stack([t * (j + 1) for j in range(4)])
    q = ref + offset
    z = np.zeros_like(q)
    return SimulationResult(
        t=t, q=q, qd=z, q_ref=ref, qd_ref=z, u=z, logs={"gains": np.zeros((11, 3, 4))}, x=q
    )


def _panels(fig):
    """The joint panels (not the zoom insets, which are children of a panel)."""
    return [ax for ax in fig.get_axes() if ax.get_visible() and ax in fig.axes[:4]]


def test_figures_have_one_panel_per_joint_with_the_data() -> None:
    results = {"PID": _result(0.1), "FPID": _result(0.01)}
    fig = figure10(results, zoom=False)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 4
    # Panel 3 (joint 3) holds the reference and both runs.
    ydata = [line.get_ydata() for line in axes[2].get_lines()]
    np.testing.assert_allclose(ydata[0], results["PID"].q_ref[:, 2])
    np.testing.assert_allclose(ydata[1], results["PID"].q[:, 2])
    fig11 = figure11(results)
    err = fig11.axes[1].get_lines()[0].get_ydata()
    np.testing.assert_allclose(err, -0.1)


def _is_format(path, fmt: str) -> bool:
    data = path.read_bytes()
    if fmt == "png":
        return data[:8] == b"\x89PNG\r\n\x1a\n"
    if fmt == "pdf":
        return data[:5] == b"%PDF-"
    return ET.fromstring(data).tag == "{http://www.w3.org/2000/svg}svg"


# ---------------------------------------------------------------------------- issue 16, item 7
def test_item7_file_names_carry_the_case_and_all_three_formats(tmp_path) -> None:
    results = {"PID": _result(0.0)}
    top = save_figures(results, tmp_path, case="top")
    assert FORMATS == ("png", "svg", "pdf")
    assert [p.name for p in top] == [
        f"figure{n}_top.{ext}" for n in (10, 11) for ext in ("png", "svg", "pdf")
    ]
    for p in top:
        assert _is_format(p, p.suffix[1:]), p
    before = {p: p.read_bytes() for p in top}
    side = save_figures({"PID": _result(0.2)}, tmp_path, case="side", formats=["svg"])
    assert [p.name for p in side] == ["figure10_side.svg", "figure11_side.svg"]
    # a side run never overwrites the top run's figures
    assert all(p.read_bytes() == data for p, data in before.items())
    # the vector files carry no creation date: the same runs give the same bytes
    again = save_figures(results, tmp_path / "again", case="top", formats=["svg", "pdf"])
    for p in again:
        assert p.read_bytes() == (tmp_path / p.name).read_bytes()


def test_item7_titles_name_the_case() -> None:
    results = {"PID": _result(0.0)}
    assert "case 'side'" in figure10(results, case="side")._suptitle.get_text()
    assert "case 'top'" in figure11(results, case="top")._suptitle.get_text()
    assert "Figure 10" in figure10(results)._suptitle.get_text()


def test_item7_bad_case_or_format_is_refused_before_writing(tmp_path) -> None:
    with raises(ValueError, match="case"):
        save_figures({"PID": _result(0.0)}, tmp_path, case="../top")
    with raises(ValueError, match="format"):
        save_figures({"PID": _result(0.0)}, tmp_path, case="top", formats=["jpg"])
    with raises(ValueError, match=str(tmp_path / "f")):
        (tmp_path / "f").write_text("a file, not a folder")
        save_figures({"PID": _result(0.0)}, tmp_path / "f", case="top")
    assert sorted(os.listdir(tmp_path)) == ["f"]


def _close(offsets: list[float]) -> dict[str, SimulationResult]:
    """Controllers on a 1-rad quintic motion whose errors differ by tens of microradians."""
    t = np.linspace(0.0, 10.0, 1001)
    s = t / 10.0
    ref = np.column_stack([(j + 1) * (10 * s**3 - 15 * s**4 + 6 * s**5) for j in range(4)])
    bump = np.sin(np.pi * s)[:, None]  # errors peak mid-motion, as tracking errors do
    out = {}
    for name, off in zip(("PID", "FPID", "ANFIS-PID"), offsets, strict=True):
        q = ref - off * bump
        z = np.zeros_like(q)
        out[name] = SimulationResult(t=t, q=q, qd=z, q_ref=ref, qd_ref=z, u=z, x=q)
    return out


def _separation(ax, results, j: int) -> float:
    """Smallest vertical distance between two controllers' curves in ``ax``, in pixels,
    at the centre of the axes' time range (matplotlib's data-to-display transform)."""
    t0, t1 = ax.get_xlim()
    tc = 0.5 * (t0 + t1)
    ys = sorted(np.interp(tc, r.t, r.q[:, j]) for r in results.values())
    pix = [ax.transData.transform((tc, y))[1] for y in ys]
    return float(np.min(np.diff(pix)))


@pytest.mark.parametrize("offsets", [[4e-4, 3.6e-4, 3.0e-4], [1e-5, 2e-5, 4e-5]])
def test_item7_figure10_zoom_separates_every_controller(offsets) -> None:
    results = _close(offsets)
    fig = figure10(results, case="top")
    fig.canvas.draw()
    for j, ax in enumerate(fig.axes[:4]):
        insets = [c for c in ax.child_axes]
        assert len(insets) == 1, "one zoom inset per joint panel"
        inset = insets[0]
        labels = [line.get_label() for line in inset.get_lines()]
        assert set(results) <= set(labels)
        # On the joint's panel the controllers lie within a pixel of each other; in the zoom
        # (which holds the reference too) each is at least 4 pixels from the next.
        assert _separation(ax, results, j) < 1.0
        assert _separation(inset, results, j) > 4.0


def test_item7_zoom_window_keeps_the_spread_a_quarter_of_the_height() -> None:
    # Oracle: the window's definition (docstring): centred on the largest spread, drift
    # across it at most three times that spread, so spread / height >= 1/4 (before margins).
    t = np.linspace(0.0, 1.0, 1001)
    a = t.copy()
    b = t + 1e-3 * np.exp(-(((t - 0.3) / 0.05) ** 2))
    t_lo, t_hi, y_lo, y_hi = zoom_window(t, [a, b])
    assert t_lo < 0.3 < t_hi
    assert abs(0.5 * (t_lo + t_hi) - 0.3) < 2e-3
    height = (y_hi - y_lo) / 1.2  # 10 % margin each side
    assert 1e-3 / height >= 0.25 - 1e-9


def test_empty_results_raise() -> None:
    with raises(ValueError, match="empty"):
        figure10({})


def test_open_loop_results_raise() -> None:
    ok = _result(0.0)
    open_loop = SimulationResult(t=ok.t, q=ok.q, qd=ok.qd, q_ref=None, qd_ref=None, u=ok.u, x=ok.x)
    for make in (figure10, figure11):
        with raises(ValueError, match="open-loop"):
            make({"PID": ok, "open": open_loop})


# ---------------------------------------------------------------------------- issue 21, item 10
def _reference_inside(inset) -> bool:
    """Whether the inset's reference line (the first, drawn in black) lies inside its
    y-limits over its whole x-range (its samples inside and its values at both ends)."""
    line = inset.get_lines()[0]
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    (x0, x1), (y0, y1) = inset.get_xlim(), inset.get_ylim()
    inside = (x > x0) & (x < x1)
    values = np.concatenate([y[inside], np.interp([x0, x1], x, y)])
    return bool(np.all((values >= y0) & (values <= y1)))


@pytest.mark.parametrize(
    "offsets",
    [
        [5.2e-5, 5.25e-5, 4.8e-5],  # Table 1's joint 1: errors far above the controllers' spread
        [3.672e-3, 3.670e-3, 3.316e-3],  # joint 3
        [4e-4, 3.6e-4, 3.0e-4],
    ],
)
def test_item10_figure10_insets_contain_the_reference_line(offsets) -> None:
    results = _close(offsets)
    fig = figure10(results, case="top")
    fig.canvas.draw()
    for j, ax in enumerate(fig.axes[:4]):
        (inset,) = ax.child_axes
        assert inset.get_lines()[0].get_color() == "k"  # the reference, as on the panel
        assert _reference_inside(inset), f"joint {j + 1}: the reference is outside the zoom"
        # the controllers that differ by several % of their error stay apart in the zoom
        # (PID and FPID, 0.05 % apart on joint 3, overlap at the scale of the error)
        t0, t1 = inset.get_xlim()
        ys = sorted(np.interp(0.5 * (t0 + t1), r.t, r.q[:, j]) for r in results.values())
        pix = [inset.transData.transform((0.5 * (t0 + t1), y))[1] for y in ys]
        assert np.max(np.diff(pix)) > 2.0
