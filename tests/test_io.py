"""Tests of hedgedyn's one output helper (hedgedyn/_io.py).

Oracles: the operating system itself -- a file created by a plain ``open(path, "w")`` under
the same umask has the permissions every program's files get (POSIX ``open(2)``: mode
``0666 & ~umask``); the JSON grammar of RFC 8259 (no ``NaN`` or ``Infinity`` tokens), checked
by a parser that refuses them; paths that cannot be written even by root (``/proc`` accepts no
new files; a regular file cannot be a folder).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest
from conftest import raises

from hedgedyn import _io
from hedgedyn.errors import InputError


@pytest.fixture
def umask():
    """Set a umask for one test and restore the previous one."""
    saved = os.umask(0o022)
    os.umask(saved)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(saved)


def _mode(path: Path) -> int:
    return path.stat().st_mode & 0o777


def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


# ---------------------------------------------------------------------------- issue 16, item 4
@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_item4_files_get_the_permissions_of_the_umask(tmp_path, umask, mask) -> None:
    umask(mask)
    oracle = tmp_path / "plain.txt"
    with open(oracle, "w") as fh:  # what any other program's file gets
        fh.write("x")
    for write in (
        lambda p: _io.write_text(p, "hello\n"),
        lambda p: _io.write_json(p, {"a": 1}),
        lambda p: _io.atomic_write(p, lambda tmp: tmp.write_bytes(b"\x00\x01")),
    ):
        target = tmp_path / f"out{mask:o}"
        write(target)
        assert _mode(target) == _mode(oracle) == 0o666 & ~mask
        target.unlink()


def test_item4_atomic_write_keeps_the_old_file_and_no_temporary(tmp_path) -> None:
    target = tmp_path / "data.json"
    _io.write_json(target, {"v": 1})

    def half_then_fail(tmp: Path) -> None:
        tmp.write_text('{"v": 2, "trunc')
        raise RuntimeError("interrupted mid-write")

    with pytest.raises(RuntimeError, match="interrupted"):
        _io.atomic_write(target, half_then_fail)
    assert _strict(target.read_text()) == {"v": 1}
    assert sorted(os.listdir(tmp_path)) == ["data.json"]


# ---------------------------------------------------------------------------- issue 16, item 5
@pytest.mark.parametrize(
    "make_path",
    [
        lambda tmp: Path("/proc/hedgedyn-test-out.json"),  # /proc takes no new files
        lambda tmp: tmp / "a_file" / "out.json",  # a file where a folder should be
        lambda tmp: tmp,  # a directory where a file should be
    ],
    ids=["proc", "file-as-folder", "directory"],
)
def test_item5_errors_name_the_users_path_not_a_temporary_file(tmp_path, make_path) -> None:
    (tmp_path / "a_file").write_text("not a folder")
    path = make_path(tmp_path)
    with raises(InputError) as info:
        _io.write_text(path, "x")
    assert repr(str(path)) in str(info.value)
    assert ".tmp" not in str(info.value)
    with raises(InputError) as info:
        _io.check_output_path(path, what="--json file")
    assert str(info.value).startswith(f"--json file {str(path)!r}")
    assert sorted(os.listdir(tmp_path)) == ["a_file"]  # nothing left behind


def test_item5_check_output_path_accepts_creatable_paths_and_creates_nothing(tmp_path) -> None:
    assert _io.check_output_path(tmp_path / "out.json") == tmp_path / "out.json"
    assert _io.check_output_dir(tmp_path / "figs") == tmp_path / "figs"
    assert list(tmp_path.iterdir()) == []
    with raises(InputError, match="empty"):
        _io.check_output_path("")


def test_item5_check_output_dir_refuses_files_and_unwritable_places(tmp_path) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    with raises(InputError, match=f"figures folder {str(f)!r} is not a directory"):
        _io.check_output_dir(f, what="figures folder")
    with raises(InputError, match="is not a directory"):
        _io.check_output_dir(f / "sub", what="figures folder")
    # root may write anywhere os.access says: /proc is refused by the write probe
    with raises(InputError, match="cannot write in '/proc'"):
        _io.check_output_dir("/proc/hedgedyn-figs", what="figures folder")


def test_make_output_dir_creates_the_folder_or_names_the_users_path(tmp_path) -> None:
    folder = tmp_path / "anim"
    assert _io.make_output_dir(folder, what="animations folder") == folder and folder.is_dir()
    assert _io.make_output_dir(folder) == folder  # an existing folder is fine
    with raises(InputError, match="animations folder"):  # not its missing parents
        _io.make_output_dir(tmp_path / "missing" / "top", what="animations folder")
    f = tmp_path / "a_file"
    f.write_text("x")
    with raises(InputError, match=f"animations folder {str(f / 'sub')!r}.*not a directory"):
        _io.make_output_dir(f / "sub", what="animations folder")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_item5_read_only_folder_is_refused(tmp_path) -> None:  # pragma: no cover - non-root
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with raises(InputError, match="cannot write in"):
            _io.check_output_path(ro / "out.json")
    finally:
        ro.chmod(0o700)


# ---------------------------------------------------------------------------- issue 16, item 1
def test_item1_json_is_strict_with_null_for_missing_numbers(tmp_path) -> None:
    data = {"mae": [0.1, math.nan], "ratio": math.inf, "nested": {"x": (-math.inf, 2)}}
    text = _io.json_text(data)
    assert _strict(text) == {"mae": [0.1, None], "ratio": None, "nested": {"x": [None, 2]}}
    path = _io.write_json(tmp_path / "out.json", data)
    assert _strict(path.read_text()) == _strict(text)


# ---------------------------------------------------------------------------- issue 21, item 6
def test_item6_a_missing_folder_is_an_error_naming_it(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for path in ("missing/q/x.fis", tmp_path / "missing" / "x.json"):
        folder = str(Path(path).parent)
        for write in (
            lambda p: _io.write_text(p, "x"),
            lambda p: _io.write_json(p, {"a": 1}),
            lambda p: _io.atomic_write(p, lambda tmp: tmp.write_bytes(b"x")),
        ):
            with raises(InputError, match=f"the folder {folder!r} does not exist"):
                write(path)
        with raises(InputError, match=f"the folder {folder!r} does not exist"):
            _io.check_output_path(path, what="--json file")
    # an output folder: that one folder may be made, not its missing parents
    with raises(InputError, match=r"its parent folder 'nope' does not exist"):
        _io.check_output_dir("nope/figs", what="figures folder")
    with raises(InputError, match=r"its parent folder 'nope' does not exist"):
        _io.make_output_dir("nope/figs", what="figures folder")
    assert list(tmp_path.iterdir()) == []  # nothing created on the way
    assert _io.make_output_dir("figs") == Path("figs") and (tmp_path / "figs").is_dir()
    assert _io.make_output_dir("figs") == Path("figs")  # an existing folder is fine
    # a file in the current folder (no folder part) is written
    assert _io.write_text("plain.txt", "y").read_text() == "y"
