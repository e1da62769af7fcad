"""The robustness report: how the controllers' tracking errors spread under perturbations.

From a sweep table (:mod:`~hedgedyn.studies.sweep`) this module computes, per perturbation family
and controller, the number of runs and failures and the distribution (median, quartiles, maximum)
of the mean absolute error and root mean square error of each joint (Table 1's metrics, rad);
two comparisons that bear on the seed paper's claim of better "anti-interference and adaptive
abilities" (abstract):

* :func:`paired_comparison`: the controllers run on the *same* scenarios (same family and
  sample index), so controller A can be compared with B sample by sample: the median of the
  ratios :math:`e_A/e_B` and the fraction of samples in which A has the smaller error;
* :func:`degradation`: each controller's median error under a family divided by its own
  error in the nominal run -- how much a perturbation costs it, whatever its nominal accuracy.

:func:`write_report` writes a text report, a tidy summary table (CSV) and box or violin plots
(one PNG per family, MAE and RMSE per joint per controller), each file atomically.
``hedgedyn robustness`` (:mod:`hedgedyn.cli`) runs or resumes the sweep and writes the
report.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from hedgedyn._io import atomic_write, fit_lines, make_output_dir, write_text
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.paper.data import CONTROLLERS
from hedgedyn.studies.perturbations import FAMILIES
from hedgedyn.studies.sweep import read_table

__all__ = [
    "METRICS",
    "PLOT_KINDS",
    "REPORT_WIDTH",
    "degradation",
    "format_report",
    "paired_comparison",
    "plot_family",
    "summarize",
    "write_report",
]

#: Metrics of the report (Table 1's).
METRICS: Final[tuple[str, ...]] = ("mae", "rmse")
#: Kinds of distribution plot.
PLOT_KINDS: Final[tuple[str, ...]] = ("box", "violin")
_N_JOINTS: Final[int] = 4


def _columns(table: Any) -> dict[str, list[Any]]:
    """The table as a dict of Python lists (a pyarrow Table, a mapping, or a file path)."""
    if isinstance(table, (str, Path)):
        table = read_table(table)
    if hasattr(table, "to_pydict"):
        return table.to_pydict()
    if isinstance(table, Mapping):
        return {k: list(v) for k, v in table.items()}
    raise InputTypeError(f"expected a sweep table (pyarrow.Table, mapping or path), got {table!r}")


def _ordered(values: Sequence[str], order: Sequence[str]) -> list[str]:
    present = list(dict.fromkeys(values))
    known = [v for v in order if v in present]
    return known + sorted(v for v in present if v not in order)


def _controllers(cols: Mapping[str, list[Any]]) -> list[str]:

    return _ordered(cols["controller"], CONTROLLERS)


def _families(cols: Mapping[str, list[Any]]) -> list[str]:
    return _ordered(cols["family"], list(FAMILIES))


def _values(
    cols: Mapping[str, list[Any]], family: str, controller: str, key: str
) -> dict[int, float]:
    """Successful runs' ``key`` by sample index."""
    out = {}
    for f, c, s, ok, v in zip(
        cols["family"], cols["controller"], cols["sample"], cols["success"], cols[key], strict=True
    ):
        if f == family and c == controller and ok and v is not None:
            out[int(s)] = float(v)
    return out


def summarize(table: Any) -> list[dict[str, Any]]:
    """Per family, controller, metric and joint: runs, failures and the error distribution.

    Parameters
    ----------
    table : pyarrow.Table, mapping of columns, or path
        A sweep table (:func:`hedgedyn.studies.sweep.run_sweep`).

    Returns
    -------
    list of dict
        Keys ``family, controller, metric, joint, n_runs, n_failed, median, q25, q75, max``
        (errors in rad; the statistics are over the successful runs, ``nan`` if none).
    """
    cols = _columns(table)
    rows = []
    for fam in _families(cols):
        for ctrl in _controllers(cols):
            runs = [
                ok
                for f, c, ok in zip(
                    cols["family"], cols["controller"], cols["success"], strict=True
                )
                if f == fam and c == ctrl
            ]
            if not runs:
                continue
            n_failed = sum(not ok for ok in runs)
            for metric in METRICS:
                for j in range(_N_JOINTS):
                    v = np.array(list(_values(cols, fam, ctrl, f"{metric}_{j + 1}").values()))
                    stats = np.percentile(v, [50, 25, 75, 100]) if v.size else np.full(4, np.nan)
                    rows.append(
                        {
                            "family": fam,
                            "controller": ctrl,
                            "metric": metric,
                            "joint": j + 1,
                            "n_runs": len(runs),
                            "n_failed": n_failed,
                            "median": float(stats[0]),
                            "q25": float(stats[1]),
                            "q75": float(stats[2]),
                            "max": float(stats[3]),
                        }
                    )
    return rows


def paired_comparison(table: Any, a: str, b: str, *, metric: str = "mae") -> list[dict[str, Any]]:
    """Compare controller ``a`` with ``b`` on the scenarios both ran successfully.

    Returns
    -------
    list of dict
        Per family and joint: ``n_pairs``, ``median_ratio`` (median over samples of
        :math:`e_a/e_b`) and ``a_better`` (fraction of samples with :math:`e_a < e_b`);
        ``nan`` where there is no pair.
    """
    if metric not in METRICS:
        raise InputError(f"metric must be one of {METRICS}, got {metric!r}")
    cols = _columns(table)
    for name in (a, b):
        if name not in cols["controller"]:
            raise InputError(f"controller {name!r} is not in the table")
    out = []
    for fam in _families(cols):
        for j in range(_N_JOINTS):
            key = f"{metric}_{j + 1}"
            va, vb = _values(cols, fam, a, key), _values(cols, fam, b, key)
            common = sorted(set(va) & set(vb))
            ratios = np.array([va[s] / vb[s] for s in common if vb[s] > 0])
            better = np.array([va[s] < vb[s] for s in common])
            out.append(
                {
                    "family": fam,
                    "joint": j + 1,
                    "n_pairs": len(common),
                    "median_ratio": float(np.median(ratios)) if ratios.size else math.nan,
                    "a_better": float(np.mean(better)) if better.size else math.nan,
                }
            )
    return out


def degradation(table: Any, *, metric: str = "mae") -> list[dict[str, Any]]:
    """Each controller's median error under each family over its own nominal error.

    Returns
    -------
    list of dict
        Per family, controller and joint: ``ratio`` = median(e under family) / e(nominal);
        ``nan`` when the table has no successful nominal run of that controller.
    """
    if metric not in METRICS:
        raise InputError(f"metric must be one of {METRICS}, got {metric!r}")
    cols = _columns(table)
    out = []
    for ctrl in _controllers(cols):
        for fam in _families(cols):
            for j in range(_N_JOINTS):
                key = f"{metric}_{j + 1}"
                nominal = list(_values(cols, "nominal", ctrl, key).values())
                vals = list(_values(cols, fam, ctrl, key).values())
                ratio = (
                    float(np.median(vals)) / nominal[0]
                    if nominal and vals and nominal[0] > 0
                    else math.nan
                )
                out.append({"family": fam, "controller": ctrl, "joint": j + 1, "ratio": ratio})
    return out


#: Longest line of :func:`format_report` (a terminal's 100 columns).
REPORT_WIDTH: Final[int] = 100


def _fmt(x: float) -> str:
    return "    nan   " if not math.isfinite(x) else f"{x:10.3e}"


def format_report(table: Any) -> str:
    """The report as plain text, no line longer than :data:`REPORT_WIDTH` (100) characters:
    per family, the runs and failures, the median [quartiles] of MAE and RMSE per joint per
    controller (one line each), the degradation from nominal and the paired comparison with
    the first controller."""
    cols = _columns(table)
    summary = summarize(cols)
    ctrls = _controllers(cols)
    lines = [
        "Robustness of the trajectory tracking (errors in rad; median [q25, q75] over the "
        "successful runs)",
        "",
    ]
    base = ctrls[0]
    pairs = {
        (c, m): {(r["family"], r["joint"]): r for r in paired_comparison(cols, c, base, metric=m)}
        for c in ctrls[1:]
        for m in METRICS
    }
    degr = {
        m: {
            (r["family"], r["controller"], r["joint"]): r["ratio"]
            for r in degradation(cols, metric=m)
        }
        for m in METRICS
    }
    for fam in _families(cols):
        rows = [r for r in summary if r["family"] == fam]
        desc = FAMILIES[fam].description if fam in FAMILIES else ""
        lines.append(f"== {fam}: {desc}")
        counts = {r["controller"]: (r["n_runs"], r["n_failed"]) for r in rows}
        lines.append(
            "   runs (failed): "
            + ", ".join(f"{c} {counts[c][0]} ({counts[c][1]})" for c in ctrls if c in counts)
        )
        width = max(len(c) for c in ctrls)
        for m in METRICS:
            for j in range(1, _N_JOINTS + 1):
                label = f"   {m.upper():4} joint {j}"
                for c in ctrls:
                    r = next(
                        (
                            x
                            for x in rows
                            if x["controller"] == c and x["metric"] == m and x["joint"] == j
                        ),
                        None,
                    )
                    if r is None:
                        continue
                    line = (
                        f"{label:16} {c:<{width}} {_fmt(r['median'])} "
                        f"[{_fmt(r['q25'])},{_fmt(r['q75'])}] "
                        f"x{degr[m].get((fam, c, j), math.nan):.2f}"
                    )
                    p = pairs[(c, m)].get((fam, j)) if c != base else None
                    if p and p["n_pairs"]:
                        line += (
                            f"  /{base} {p['median_ratio']:.3f}, better "
                            f"{round(p['a_better'] * p['n_pairs'])}/{p['n_pairs']}"
                        )
                    lines.append(line)
                    label = ""
        lines.append("")
    lines += [
        "xN: median under the family / the controller's own nominal error.",
        f"/{base}: median of the paired ratios C/{base}; better k/n: in k of the n paired samples",
        "the controller had the smaller error.",
    ]
    # a terminal's width: a line longer than REPORT_WIDTH (a long family description) wraps
    return "\n".join(fit_lines(lines, REPORT_WIDTH))


def plot_family(table: Any, family: str, path: str | Path, *, kind: str = "box") -> Path:
    """Box or violin plots of MAE and RMSE per joint and controller under one family.

    A 2 x 4 grid (MAE, RMSE x joints 1-4), one box or violin per controller over the family's
    successful runs, log scale; the title gives the runs and failures. Written atomically (PNG).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if kind not in PLOT_KINDS:
        raise InputError(f"kind must be one of {PLOT_KINDS}, got {kind!r}")
    cols = _columns(table)
    if family not in cols["family"]:
        raise InputError(f"family {family!r} is not in the table")
    ctrls = _controllers(cols)
    fig, axes = plt.subplots(2, _N_JOINTS, figsize=(13, 6), squeeze=False)
    counts = []
    for c in ctrls:
        n = [
            ok
            for f, cc, ok in zip(cols["family"], cols["controller"], cols["success"], strict=True)
            if f == family and cc == c
        ]
        if n:
            counts.append(f"{c}: {len(n)} runs, {sum(not x for x in n)} failed")
    for i, metric in enumerate(METRICS):
        for j in range(_N_JOINTS):
            ax = axes[i][j]
            data, labels = [], []
            for c in ctrls:
                v = list(_values(cols, family, c, f"{metric}_{j + 1}").values())
                if v:
                    data.append(v)
                    labels.append(c)
            if data:
                pos = list(range(1, len(data) + 1))
                if kind == "box":
                    ax.boxplot(data, positions=pos)
                else:
                    ax.violinplot(data, positions=pos, showmedians=True)
                ax.set_xticks(pos, labels)
                ax.set_yscale("log")
            ax.set_title(f"joint {j + 1}")
            if j == 0:
                ax.set_ylabel(f"{metric.upper()} (rad)")
            ax.grid(True, which="both", alpha=0.3)
    desc = FAMILIES[family].description if family in FAMILIES else family
    fig.suptitle(f"{family}: {desc}\n" + "; ".join(counts))
    fig.tight_layout()
    target = Path(path)
    try:
        atomic_write(target, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    finally:
        plt.close(fig)
    return target


def _summary_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def write_report(table: Any, out_dir: str | Path, *, kind: str = "box") -> list[Path]:
    """Write ``report.txt``, ``summary.csv`` and ``<family>.png`` for every family to
    ``out_dir``; return the paths. Every file is written atomically."""
    if kind not in PLOT_KINDS:
        raise InputError(f"kind must be one of {PLOT_KINDS}, got {kind!r}")
    cols = _columns(table)
    d = make_output_dir(out_dir, what="report folder")
    paths = [
        write_text(d / "report.txt", format_report(cols) + "\n"),
        write_text(d / "summary.csv", _summary_csv(summarize(cols))),
    ]
    for fam in _families(cols):
        paths.append(plot_family(cols, fam, d / f"{fam}.png", kind=kind))
    return paths
