"""Every tutorial's Python code runs (STYLE.md lesson 10: examples run in CI).

Each ``.. code-block:: python`` of a page in docs/tutorials/ is executed in order in one
namespace, in a temporary working directory; the blocks carry their own asserts.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"
_BLOCK = re.compile(r"\.\. code-block:: python\n((?:\n|[ ]{3,}.*\n)+)")
# Run by their own test modules already (tests/test_anfis_training.py).
_ELSEWHERE = {"anfis.rst"}


def _pages() -> list[Path]:
    return sorted(p for p in TUTORIALS.glob("*.rst") if p.name not in _ELSEWHERE)


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.stem)
def test_tutorial_code_runs(page: Path, tmp_path, monkeypatch) -> None:
    blocks = _BLOCK.findall(page.read_text())
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": f"tutorial_{page.stem}"}
    for i, block in enumerate(blocks):
        code = compile(textwrap.dedent(block), f"{page.name}[block {i}]", "exec")
        exec(code, namespace)


# ---------------------------------------------------------------------------- issue 16, item 16
DOCS = TUTORIALS.parent
ROOT = DOCS.parent


def _toctree(page: Path) -> tuple[list[str], str]:
    """Entries and options of the first toctree of an .rst page."""
    text = page.read_text()
    block = text[text.index(".. toctree::") :].split("\n\n", 2)
    options, entries = block[0], block[1] if len(block) > 1 else ""
    return [e.strip() for e in entries.splitlines() if e.strip()], options


def test_item16_toctrees_are_curated_not_globbed() -> None:
    for page in (DOCS / "index.rst", DOCS / "theory" / "index.rst", TUTORIALS / "index.rst"):
        assert ":glob:" not in page.read_text(), page
    root, _ = _toctree(DOCS / "index.rst")
    assert root[0] == "tutorials/getting_started"  # getting started first
    assert root[1:3] == ["tutorials/index", "theory/index"]
    tutorials, _ = _toctree(TUTORIALS / "index.rst")
    # learning order: start, the arm's geometry, then open loop before closed loop (and seeing
    # it move), the fuzzy
    # and ANFIS libraries, your own controller, studies of many runs
    assert tutorials == [
        "getting_started",
        "kinematics",
        "open_loop",
        "closed_loop",
        "animation",
        "fuzzy",
        "anfis",
        "custom_controller",
        "model_based",
        "parametric",
        "fmu",
        "sweep",
        "calibration",
    ]
    assert sorted(tutorials) == sorted(
        p.stem for p in TUTORIALS.glob("*.rst") if p.stem != "index"
    )


def test_item16_theory_follows_the_papers_sections() -> None:
    # Oracle: the seed paper's sections (../shared/seed: 2.1 mechanical structure, 3.1
    # kinematics, 3.2 trajectory planning, 4.1 the manipulator's model, 4.2 the hydraulic
    # system, 4.3 their coupling, 4.4 the controllers: PID base, 4.4.1 fuzzy PID, 4.4.2
    # ANFIS-PID, 5 results), hedgedyn's own pages placed by the section they serve.
    section = {
        "overview": 2.0,
        "urdf": 2.1,
        "kinematics": 3.1,
        "trajectory": 3.2,
        "dynamics": 4.1,
        "hydraulics": 4.2,
        "parameters": 4.21,  # the values of 4.2's parameters
        "plant": 4.3,
        "pid": 4.4,
        "tuning": 4.41,  # the base gains of 4.4's PID
        "fuzzy": 4.441,
        "anfis": 4.442,
        "anfis_benchmarks": 4.4421,  # Jang's benchmarks of the ANFIS of 4.4.2
        "anfis_pid": 4.4422,
        "model_based": 4.45,  # beyond the paper: model-based controllers on 4.4's loop
        "metrics": 5.0,
        "robustness": 5.1,
        "sensitivity": 5.12,  # which assumption decides section 5's comparison
        "calibration": 5.15,  # the paper's unknowns fitted to section 5's PID row
        "performance": 5.2,
    }
    pages, _ = _toctree(DOCS / "theory" / "index.rst")
    assert pages == sorted(section, key=section.get)
    assert set(pages) == {p.stem for p in (DOCS / "theory").glob("*.rst")} - {"index"}


def test_item16_every_public_module_has_an_api_section() -> None:
    import pkgutil

    import hedgedyn

    modules = {"hedgedyn"} | {
        m.name
        for m in pkgutil.walk_packages(hedgedyn.__path__, "hedgedyn.")
        if not any(part.startswith("_") for part in m.name.split("."))
    }
    documented = set(re.findall(r"\.\. automodule:: (\S+)", _api_text()))
    assert modules <= documented, sorted(modules - documented)


def _api_text() -> str:
    return "\n".join(p.read_text() for p in sorted((DOCS / "api").glob("*.rst")))


def test_item16_ci_builds_nitpicky_and_the_docs_extra_has_the_extensions() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    assert "sphinx-build -n -W --keep-going -b html docs docs/_build/html" in ci
    pyproject = (ROOT / "pyproject.toml").read_text()
    docs_extra = pyproject[pyproject.index("docs = [") :].split("]", 1)[0]
    for dist in ("sphinx-autodoc-typehints", "sphinx-argparse"):
        assert dist in docs_extra
    assert ".. argparse::" in (DOCS / "api" / "cli.rst").read_text()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One nitpicky, warnings-as-errors build of the docs, offline (about 30 s)."""
    pytest.importorskip("sphinx_autodoc_typehints")
    pytest.importorskip("sphinxarg")
    pytest.importorskip("sphinx-mathjax-offline")  # the docs extra's bundled MathJax
    import os
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("docs")
    env = {**os.environ, "HEDGEDYN_DOCS_OFFLINE": "1", "HEDGEDYN_INTERSPHINX_DIR": str(out)}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "sphinx", "-n", "-W", "--keep-going", "-q", "-b", "html"]
    cmd += ["-d", str(out / "doctrees"), str(DOCS), str(out / "html")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    return proc, out


@pytest.mark.timeout(900)  # the first test of the module's build pays for it (minutes, loaded)
def test_item16_nitpicky_build_is_clean_without_network(built) -> None:
    proc, _ = built
    warnings = [line for line in proc.stderr.splitlines() if "WARNING" in line or "ERROR" in line]
    assert proc.returncode == 0 and not warnings, "\n".join(warnings[:30]) or proc.stderr[-3000:]


def _objects(out: Path) -> dict[str, object]:
    import pickle

    with open(out / "doctrees" / "environment.pickle", "rb") as fh:
        env = pickle.load(fh)
    return env.domaindata["py"]["objects"]


def test_item16_public_objects_are_documented_once_where_they_are_imported_from(built) -> None:
    import importlib
    import inspect
    import pkgutil

    import hedgedyn

    _, out = built
    objects = _objects(out)
    # the examples of the issue: documented at the path users import them from
    for name in ("hedgedyn.fuzzy.Fis", "hedgedyn.HydraulicArm", "hedgedyn.simulate",
                 "hedgedyn.fuzzy.write_fis" if "hedgedyn.fuzzy.write_fis" in objects
                 else "hedgedyn.write_fis", "hedgedyn.fuzzy.FisFormatError"):  # fmt: skip
        assert name in objects and not objects[name].aliased, name

    def load(name: str):
        parts = name.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
            except ImportError:
                continue
            for attr in parts[i:]:
                obj = getattr(obj, attr)
            return obj

    where: dict[int, list[str]] = {}
    for name, entry in objects.items():
        if not entry.aliased and entry.objtype in ("class", "function", "exception"):
            where.setdefault(id(load(name)), []).append(name)
    assert [v for v in where.values() if len(v) > 1] == []  # once
    modules = ["hedgedyn"] + [
        m.name
        for m in pkgutil.walk_packages(hedgedyn.__path__, "hedgedyn.")
        if not any(part.startswith("_") for part in m.name.split("."))
    ]
    missing = []
    for module in modules:
        mod = importlib.import_module(module)
        for n in getattr(mod, "__all__", ()):
            obj = getattr(mod, n)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and id(obj) not in where:
                missing.append(f"{module}.{n}")
    assert missing == []  # and every one somewhere


def test_item16_tutorial_references_are_links_and_type_hints_readable(built) -> None:
    _, out = built
    html = out / "html"
    pages = "".join(p.read_text() for p in (html / "tutorials").glob("*.html"))
    # the examples (tutorials/anfis.rst, fuzzy.rst): links now, not plain text
    for target in ("hedgedyn.fuzzy.Fis", "hedgedyn.write_fis", "hedgedyn.fuzzy.FisFormatError"):
        assert f'title="{target}"' in pages, target
    # no hedgedyn name rendered as an unlinked reference on any page
    every = "".join(p.read_text() for p in html.rglob("*.html") if "_modules" not in p.parts)
    unlinked = re.findall(
        r'(?<!>)<code class="xref py[^"]*"><span class="pre">(hedgedyn[^<]*)', every
    )
    assert unlinked == []
    api = "".join(p.read_text() for p in (html / "api").glob("*.html"))
    assert "tuple[Any" not in api and "_NestedSequence" not in api
    assert "NDArray[float64]" in re.sub(r"<[^>]+>", "", api)


def test_item16_type_hints_keep_numpys_aliases_short(monkeypatch) -> None:
    import runpy
    import types

    import numpy as np
    import numpy.typing as npt

    sat = pytest.importorskip("sphinx_autodoc_typehints")
    monkeypatch.setenv("HEDGEDYN_DOCS_OFFLINE", "1")
    conf = runpy.run_path(str(DOCS / "conf.py"))
    config = types.SimpleNamespace(
        typehints_formatter=conf["_typehint"],
        typehints_fully_qualified=False,
        always_use_bars_union=True,
        simplify_optional_unions=True,
        typehints_fixup_module_name=None,
    )
    fmt = sat.format_annotation
    # before: ndarray[tuple[Any, ...], dtype[float64]] and ArrayLike's union of eight types
    assert fmt(npt.NDArray[np.float64], config) == (
        ":py:data:`~numpy.typing.NDArray`\\ \\[:py:class:`~numpy.float64`]"
    )
    assert fmt(npt.ArrayLike, config) == ":py:data:`~numpy.typing.ArrayLike`"
    assert fmt(npt.ArrayLike | None, config) == (
        ":py:data:`~numpy.typing.ArrayLike` | :py:obj:`None`"
    )


def test_item16_cli_reference_is_generated_from_the_parser(built) -> None:
    import argparse

    from hedgedyn.cli import build_parser

    _, out = built
    page = (out / "html" / "api" / "cli.html").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command, p in sub.choices.items():
        assert command in page
        for action in p._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):  # sphinx-argparse leaves out --help
                    assert flag in page, (command, flag)


# ---------------------------------------------------------------------------- issue 21, item 10
# What a reader who has only the package cannot follow: a tracker's issue numbers and items,
# the project's internal notes. (A word "issue" in its ordinary sense -- a warning that
# Fis.evaluate issues -- is fine: the patterns need a number or a file name.)
_TRACKER = re.compile(
    r"\bissues?[ -]#?\d+|\bitem \d+ of|\(issue|#\d+\b|\bSTYLE\.md\b|\bDESIGN\.md\b"
    r"|\bthe issue's\b|\bthis issue\b|/work/",
    re.IGNORECASE,
)


def _reader_texts() -> list[Path]:
    root = Path(__file__).resolve().parents[1]
    docs = [p for p in (root / "docs").rglob("*") if p.suffix in (".rst", ".txt", ".json")]
    package = [p for p in (root / "hedgedyn").rglob("*") if p.suffix in (".py", ".toml")]
    return sorted([*docs, *package, root / "README.md"])


def test_item10_docs_and_package_sources_cite_no_tracker() -> None:
    hits = []
    for path in _reader_texts():
        if "_build" in path.parts:
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if _TRACKER.search(line):
                hits.append(f"{path.name}:{n}: {line.strip()[:100]}")
    assert not hits, "\n".join(hits[:40])
    # the pattern does catch what it is for
    for text in ("as in issue 12", "(issue 13)", "Issue 6's targets", "STYLE.md lesson 5"):
        assert _TRACKER.search(text), text


def test_item10_the_docs_extra_bundles_mathjax() -> None:
    root = Path(__file__).resolve().parents[1]
    pyproject = (root / "pyproject.toml").read_text()
    docs_extra = pyproject[pyproject.index("docs = [") :].split("]", 1)[0]
    assert "sphinx-mathjax-offline" in docs_extra
    conf = (root / "docs" / "conf.py").read_text()
    assert '"sphinx-mathjax-offline"' in conf


@pytest.mark.timeout(900)  # builds the docs if it runs first
def test_item10_built_pages_render_math_without_the_network(built) -> None:
    _, out = built
    html = out / "html"
    pages = sorted(html.rglob("*.html"))
    external = re.compile(r"<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)=\"(?:https?:)?//")
    with_math = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        # no script, stylesheet, font or image from another host: the pages work offline
        assert not external.search(text), f"{page.relative_to(html)} loads from the network"
        if "mathjax" in text.lower():
            with_math.append(page)
            src = re.search(r'<script[^>]*src="([^"]*mathjax[^"]*)"', text)
            assert src, page
            target = (page.parent / src.group(1).split("?")[0]).resolve()
            assert target.is_file() and target.is_relative_to(html.resolve()), src.group(1)
    assert len(with_math) >= 10  # the theory pages' derivations
    fonts = html / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2"
    assert any(fonts.glob("*.woff")), "MathJax's fonts are bundled too"
