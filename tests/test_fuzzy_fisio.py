"""Tests of hedgedyn/fuzzy/fisio.py: MATLAB .fis read/write.

Oracles: the fuzzylite interop fixtures (MATLAB and Octave example systems with reference
outputs computed by fuzzylite), write-then-read identity, and hand-made malformed files.
"""

from __future__ import annotations

import codecs
import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest
from conftest import raises

from hedgedyn.control.fuzzy_pid import fuzzy_pid_fis
from hedgedyn.errors import DataNotFoundError, InputError
from hedgedyn.fuzzy import FisFormatError, fis_to_string, parse_fis, read_fis, write_fis

FIXTURES = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "fuzzylite"
FIS_FILES = sorted(FIXTURES.glob("*/*/*.fis")) if FIXTURES.is_dir() else []

# Tolerances relative to each output's range.
#
# TIGHT: fuzzylite prints the references with 9 decimals; Sugeno outputs are exact sums and
# our Mamdani evaluation uses fuzzylite's own rule (200 cell midpoints), so systems whose
# parameters are exactly representable agree to rounding.
TIGHT = 1e-8
# fuzzylite compares reals with a tolerance (fl::fuzzylite::macheps = 1e-6, Op::isEq/isLt),
# e.g. a Triangle returns exactly 1 within 1e-6 of its peak; where inputs or grid points fall
# that close to an MF breakpoint the references differ from the exact formula at the 1e-6
# level (observed <= 1.4e-6 of the range).
FL_EPS = 1e-5
# The fixture .fis files print parameters with 3 decimals, while fuzzylite computed the
# references from the unrounded MATLAB originals (15 significant digits, see fuzzylite's
# examples/original/takagi-sugeno/matlab/invkine1.fis). invkine1/2 have 49 linear consequents
# with inputs up to 17, so a rounding of 5e-4 per coefficient moves outputs by up to ~1e-2;
# observed 1.1e-3 of the range.
ROUNDED = 3e-3
TOLERANCE = {
    "tank": FL_EPS,
    "tank2": FL_EPS,
    "tipper": FL_EPS,
    "tipper1": FL_EPS,
    "investment_portfolio": FL_EPS,
    "tanksg": FL_EPS,
    "tippersg": FL_EPS,
    "sugeno_tip_calculator": FL_EPS,
    "invkine1": ROUNDED,
    "invkine2": ROUNDED,
}
# Files using Octave hedges: fuzzylite's meaning of "extremely" (see Fis.hedges).
FUZZYLITE_HEDGES = {"investment_portfolio", "sugeno_tip_calculator"}


def _load(path: Path):
    fis = read_fis(
        path,
        output_samples="midpoints",  # fuzzylite Centroid: 200 cells, midpoint rule
        num_points=200,
        hedges="fuzzylite" if path.stem in FUZZYLITE_HEDGES else "octave",
    )
    data = np.loadtxt(path.with_suffix(".fld"), skiprows=1, ndmin=2)
    return fis, data[:, : fis.n_inputs], data[:, fis.n_inputs :]


@pytest.mark.skipif(not FIS_FILES, reason="../shared/fixtures/fuzzylite not present")
@pytest.mark.parametrize("path", FIS_FILES, ids=[p.stem for p in FIS_FILES])
def test_fuzzylite_fixture(path: Path) -> None:
    fis, X, Y_ref = _load(path)
    Y = fis.evaluate(X)
    span = np.array([max(v.range[1] - v.range[0], 1.0) for v in fis.outputs])
    tol = TOLERANCE.get(path.stem, TIGHT) * span
    if path.stem == "sugeno_tip_calculator":
        # fuzzylite applies a consequent hedge to the rule's activation degree and carries the
        # modified degree on to the rule's later outputs (Consequent.modify reassigns it), so
        # only the first output, CheapTip, has the per-output meaning we implement; the others
        # are checked in test_sugeno_tip_calculator_cumulative_hedges.
        Y, Y_ref, tol = Y[:, :1], Y_ref[:, :1], tol[:1]
    assert np.all(np.abs(Y - Y_ref) <= tol), f"max error {np.abs(Y - Y_ref).max(axis=0)}"
    # the compiled CasADi path gives the same values
    Yc = np.array(fis.to_casadi().map(len(X))(X.T)).T[:, : Y.shape[1]]
    np.testing.assert_allclose(Yc, Y, rtol=1e-12, atol=1e-12 * span.max())


@pytest.mark.skipif(not FIS_FILES, reason="../shared/fixtures/fuzzylite not present")
def test_sugeno_tip_calculator_cumulative_hedges() -> None:
    """Emulate fuzzylite's carried-over consequent hedges from our firing strengths."""
    path = FIXTURES / "takagi-sugeno" / "octave" / "sugeno_tip_calculator.fis"
    fis, X, Y_ref = _load(path)
    W = fis.firing_strengths(X)  # antecedent hedges (fuzzylite "extremely") included
    hedge = {
        0.2: lambda w: w * w,
        0.3: lambda w: np.where(w <= 0.5, 2 * w * w, 1 - 2 * (1 - w) ** 2),
    }
    num = np.zeros_like(Y_ref)
    den = np.zeros_like(Y_ref)
    for r, rule in enumerate(fis.rules):
        w = W[:, r]
        for o, code in enumerate(rule.consequent):
            frac = round(code - int(code), 6)
            if frac:
                w = hedge[frac](w)
            z = fis.outputs[o].mfs[int(code) - 1].params[0]
            num[:, o] += w * z
            den[:, o] += w
    np.testing.assert_allclose(num / den, Y_ref, atol=FL_EPS * 20)


@pytest.mark.skipif(not FIS_FILES, reason="../shared/fixtures/fuzzylite not present")
@pytest.mark.parametrize("path", FIS_FILES[::3], ids=[p.stem for p in FIS_FILES[::3]])
def test_fixture_round_trip(path: Path, tmp_path: Path) -> None:
    fis = read_fis(path)
    back = read_fis(write_fis(fis, tmp_path / "copy.fis"))
    assert back == fis
    X = _load(path)[1][::37]
    np.testing.assert_array_equal(back.evaluate(X), fis.evaluate(X))


def test_round_trip_is_exact(tmp_path: Path) -> None:
    fis = fuzzy_pid_fis()  # gaussmf sigmas with 16 significant digits
    back = read_fis(write_fis(fis, tmp_path / "pid.fis"))
    assert back == fis
    X = np.random.default_rng(0).uniform([-6, -3], [6, 3], (50, 2))
    np.testing.assert_array_equal(back.evaluate(X), fis.evaluate(X))
    assert fis_to_string(back) == fis_to_string(fis)


def test_reads_matlab_style_text() -> None:
    """MATLAB writefis layout: no spaces before the comma, integers, % comments."""
    text = """% written by MATLAB
[System]
Name='tipper'
Type='mamdani'
Version=2.0
NumInputs=2
NumOutputs=1
NumRules=3
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='service'
Range=[0 10]
NumMFs=3
MF1='poor':'gaussmf',[1.5 0]
MF2='good':'gaussmf',[1.5 5]
MF3='excellent':'gaussmf',[1.5 10]

[Input2]
Name='food'
Range=[0 10]
NumMFs=2
MF1='rancid':'trapmf',[0 0 1 3]
MF2='delicious':'trapmf',[7 9 10 10]

[Output1]
Name='tip'
Range=[0 30]
NumMFs=3
MF1='cheap':'trimf',[0 5 10]
MF2='average':'trimf',[10 15 20]
MF3='generous':'trimf',[20 25 30]

[Rules]
1 1, 1 (1) : 2
2 0, 2 (1) : 1
3 2, 3 (1) : 2
"""
    fis = parse_fis(text)
    assert fis.input_names == ("service", "food") and fis.outputs[0].mf_names[2] == "generous"
    # MathWorks evalfis page values
    np.testing.assert_allclose(
        fis.evaluate([[2, 1], [4, 5], [7, 8]])[:, 0], [7.0169, 14.4585, 20.3414], atol=5e-5
    )


GOOD = fis_to_string(fuzzy_pid_fis()).splitlines()


def _with(line_no: int, new: str | None) -> str:
    lines = list(GOOD)
    if new is None:
        del lines[line_no - 1]
    else:
        lines[line_no - 1] = new
    return "\n".join(lines)


def _line_of(prefix: str, start: int = 0) -> int:
    return next(i for i, line in enumerate(GOOD, start=1) if i > start and line.startswith(prefix))


@pytest.mark.parametrize(
    ("make", "line", "match"),
    [
        (
            lambda: _with(_line_of("MF2="), "MF2='NM':'triangle',[1 2 3]"),
            _line_of("MF2="),
            r"unknown type 'triangle'",
        ),
        (
            lambda: _with(_line_of("MF2="), "MF2='NM':'gaussmf',[0 2]"),
            _line_of("MF2="),
            r"sigma != 0",
        ),
        (
            lambda: _with(_line_of("MF2="), "MF2='NM':'gaussmf',[1 x]"),
            _line_of("MF2="),
            r"expected numbers",
        ),
        (
            lambda: _with(_line_of("MF2="), "MF2 'NM' gaussmf"),
            _line_of("MF2="),
            r"expected key=value",
        ),
        (
            lambda: _with(_line_of("1 1,"), "1 1 7 1 5 (1) : 1"),
            _line_of("1 1,"),
            r"rule must read",
        ),
        (
            lambda: _with(_line_of("1 1,"), "1 1, 7 1 (1) : 1"),
            _line_of("1 1,"),
            r"2 output entries",
        ),
        (
            lambda: _with(_line_of("1 1,"), "1 9, 7 1 5 (1) : 1"),
            _line_of("1 1,"),
            r"MF index 9.0 out of range",
        ),
        (
            lambda: _with(_line_of("1 1,"), "1 1, 7 1 5 (1) : 3"),
            _line_of("1 1,"),
            r"connection must be 1 or 2",
        ),
        (
            lambda: _with(_line_of("NumRules"), "NumRules=48"),
            _line_of("NumRules"),
            r"NumRules=48 but 49",
        ),
        (lambda: _with(_line_of("NumMFs"), "NumMFs=6"), _line_of("NumMFs"), r"NumMFs=6 but 7"),
        (
            lambda: _with(_line_of("AndMethod"), "AndMethod='average'"),
            _line_of("AndMethod"),
            r"and_method 'average'",
        ),
        (lambda: _with(_line_of("Range"), "Range=[6 -6]"), _line_of("Range"), r"lower <= upper"),
        (lambda: "Name='x'\n" + "\n".join(GOOD), 1, r"text before the first section"),
    ],
)
def test_malformed_files_name_the_line(make, line: int, match: str) -> None:
    with raises(FisFormatError, match=match) as info:
        parse_fis(make(), source="bad.fis")
    assert info.value.line == line
    assert str(info.value).startswith(f"bad.fis, line {line}: ")
    assert isinstance(info.value, ValueError)


def test_missing_pieces() -> None:
    with raises(FisFormatError, match=r"missing \[System\]"):
        parse_fis("[Input1]\nName='x'\nRange=[0 1]\n")
    no_range = "\n".join(line for line in GOOD if not line.startswith("Range=[-6"))
    with raises(FisFormatError, match=r"\[Input1\] has no Range="):
        parse_fis(no_range)
    with raises(FisFormatError, match=r"NumInputs=3 but 2"):
        parse_fis(_with(_line_of("NumInputs"), "NumInputs=3"))


def test_read_fis_names_the_file(tmp_path: Path) -> None:
    p = tmp_path / "broken.fis"
    p.write_text("[System]\nType='fuzzy'\n")
    with raises(FisFormatError, match=r"broken\.fis, line 2: Type must be"):
        read_fis(p)


def test_unknown_option_rejected() -> None:
    with raises(TypeError, match=r"unknown option"):
        parse_fis("\n".join(GOOD), num_point=10)


# ------------------------------------------------------------------------------------------
# Issue 16, item 12: encodings MATLAB writes, the file name in every error, duplicate sections
# ------------------------------------------------------------------------------------------
# MATLAB's tipper (Fuzzy Logic Toolbox example, evalfis page values as in
# test_reads_matlab_style_text) with German names: "ü", "ö", "ß" are in Latin-1 and
# Windows-1252; "€" (byte 0x80) and the curly quotes (0x93, 0x94) only in Windows-1252.
TIPPER_DE = """[System]
Name='Trinkgeld für Köche €'
Type='mamdani'
NumInputs=2
NumOutputs=1
NumRules=3

[Input1]
Name='Bedienung'
Range=[0 10]
NumMFs=3
MF1='schlecht':'gaussmf',[1.5 0]
MF2='gut':'gaussmf',[1.5 5]
MF3='ausgezeichnet':'gaussmf',[1.5 10]

[Input2]
Name='Essen'
Range=[0 10]
NumMFs=2
MF1='verdorben':'trapmf',[0 0 1 3]
MF2='köstlich':'trapmf',[7 9 10 10]

[Output1]
Name='Trinkgeld “Prozent”'
Range=[0 30]
NumMFs=3
MF1='knapp':'trimf',[0 5 10]
MF2='üblich':'trimf',[10 15 20]
MF3='großzügig':'trimf',[20 25 30]

[Rules]
1 1, 1 (1) : 2
2 0, 2 (1) : 1
3 2, 3 (1) : 2
"""


def _check_tipper_de(fis) -> None:
    assert fis.name == "Trinkgeld für Köche €"
    assert fis.output_names == ("Trinkgeld “Prozent”",)
    assert fis.outputs[0].mf_names == ("knapp", "üblich", "großzügig")
    np.testing.assert_allclose(  # MathWorks evalfis page values for the tipper
        fis.evaluate([[2, 1], [4, 5], [7, 8]])[:, 0], [7.0169, 14.4585, 20.3414], atol=5e-5
    )


@pytest.mark.parametrize("encoding", ["cp1252", "latin-1"])
def test_item12_latin1(tmp_path: Path, encoding: str) -> None:
    """MATLAB on Western Windows writes Windows-1252 (Latin-1 for these characters)."""
    text = (
        TIPPER_DE
        if encoding == "cp1252"
        else TIPPER_DE.replace(" €", "").replace("“Prozent”", "Prozent")
    )
    p = tmp_path / "tipper_de.fis"
    p.write_bytes(text.replace("\n", "\r\n").encode(encoding))  # Windows line ends too
    fis = read_fis(p)
    if encoding == "cp1252":
        _check_tipper_de(fis)
    else:
        assert fis.name == "Trinkgeld für Köche" and fis.outputs[0].mf_names[2] == "großzügig"


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be", "utf-32"])
def test_item12_utf16_with_bom(tmp_path: Path, encoding: str) -> None:
    bom = {"utf-16-le": codecs.BOM_UTF16_LE, "utf-16-be": codecs.BOM_UTF16_BE}.get(encoding, b"")
    p = tmp_path / "tipper_de.fis"
    p.write_bytes(bom + TIPPER_DE.encode(encoding))  # "utf-16"/"utf-32" write their own BOM
    _check_tipper_de(read_fis(p))


def test_item12_utf8_bom(tmp_path: Path) -> None:
    p = tmp_path / "tipper_de.fis"
    p.write_bytes(TIPPER_DE.encode("utf-8-sig"))
    _check_tipper_de(read_fis(p))
    _check_tipper_de(parse_fis("\ufeff" + TIPPER_DE))  # text read with utf-8 keeps the BOM
    plain = tmp_path / "plain.fis"
    plain.write_bytes(TIPPER_DE.encode("utf-8"))
    assert read_fis(plain) == read_fis(p)


def test_item12_decode_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "truncated16.fis"
    bad.write_bytes(codecs.BOM_UTF16_LE + "[System]\n".encode("utf-16-le") + b"\x00\xd8")
    with pytest.raises(FisFormatError, match=r"truncated16\.fis: cannot decode .* utf-16"):
        read_fis(bad)
    nobom = tmp_path / "nobom16.fis"
    nobom.write_bytes(TIPPER_DE.encode("utf-16-le"))
    with pytest.raises(FisFormatError, match=r"nobom16\.fis, line 1: .*NUL bytes"):
        read_fis(nobom)


def test_item12_duplicate_system_section(tmp_path: Path) -> None:
    p = tmp_path / "twice.fis"
    p.write_text(TIPPER_DE + "\n[System]\nName='other'\nType='sugeno'\n", encoding="utf-8")
    second = TIPPER_DE.count("\n") + 2  # the appended "[System]" line
    with pytest.raises(FisFormatError) as info:
        read_fis(p)
    assert str(info.value).startswith(f"{p}, line {second}: duplicate section [System]")
    assert info.value.line == second and "first is at line 1" in str(info.value)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ("[Rules]\n1 1, 1 (1) : 1\n", r"duplicate section \[Rules\]"),
        ("[Input2]\nName='x'\nRange=[0 1]\n", r"duplicate section \[Input2\]"),
        ("[output1]\nName='x'\nRange=[0 1]\n", r"duplicate section \[output1\]"),
    ],
)
def test_item12_any_duplicate_section(extra: str, match: str) -> None:
    with pytest.raises(FisFormatError, match=match) as info:
        parse_fis(TIPPER_DE + "\n" + extra, source="dup.fis")
    assert info.value.line == TIPPER_DE.count("\n") + 2
    assert str(info.value).startswith("dup.fis, line ")


def test_item12_duplicate_key_is_an_error() -> None:
    text = TIPPER_DE.replace("Range=[0 30]\n", "Range=[0 30]\nRange=[0 40]\n")
    line = text.splitlines().index("Range=[0 40]") + 1
    with pytest.raises(FisFormatError, match=r"duplicate key Range \(the first is at line"):
        parse_fis(text, source="k.fis")
    with pytest.raises(FisFormatError) as info:
        parse_fis(text, source="k.fis")
    assert info.value.line == line


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        # float("1..2") and int(float("inf")) escaped as a bare ValueError / OverflowError
        ("3 2, 3 (1) : 2", "3 2, 3 (1) : 1..2", r"rule connection: expected numbers"),
        ("NumRules=3", "NumRules=inf", r"numrules: expected an integer"),
        ("NumMFs=2", "NumMFs=inf", r"NumMFs: bad value 'inf'"),
    ],
)
def test_item12_every_format_error_names_the_file(
    tmp_path: Path, old: str, new: str, match: str
) -> None:
    p = tmp_path / "odd.fis"
    p.write_text(TIPPER_DE.replace(old, new), encoding="utf-8")
    with pytest.raises(FisFormatError, match=match) as info:
        read_fis(p)
    assert str(info.value).startswith(f"{p}, line ")


def test_item12_unreadable_paths_are_named(tmp_path: Path) -> None:
    missing = tmp_path / "missing.fis"
    with pytest.raises(DataNotFoundError, match=re.escape(repr(str(missing)))):
        read_fis(missing)
    with pytest.raises(InputError, match=re.escape(repr(str(tmp_path))) + " is a directory"):
        read_fis(tmp_path)


# ------------------------------------------------------------------------------------------
# Issue 16, item 5: write_fis through the one output helper (hedgedyn._io.write_text)
# ------------------------------------------------------------------------------------------
def test_item5_write_fis_errors_name_the_users_path(tmp_path: Path) -> None:
    target = tmp_path / "a_folder.fis"
    target.mkdir()
    with pytest.raises(InputError) as info:
        write_fis(fuzzy_pid_fis(), target)
    message = str(info.value)
    assert repr(str(target)) in message and ".tmp" not in message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_folder.fis"]  # no temporary left


def test_item5_write_fis_atomic_with_umask_permissions(tmp_path: Path) -> None:
    fis = fuzzy_pid_fis()
    old = os.umask(0o027)
    try:
        (tmp_path / "new").mkdir()
        path = write_fis(fis, tmp_path / "new" / "pid.fis")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640  # 0666 & ~umask, as any program's file
    assert read_fis(path) == fis
    assert sorted(p.name for p in path.parent.iterdir()) == ["pid.fis"]
    with pytest.raises(TypeError, match=r"write_fis needs a hedgedyn\.fuzzy\.Fis, got str"):
        write_fis("not a fis", tmp_path / "x.fis")  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------
# Issue 21, item 6: a file whose folder does not exist is an error naming the folder
# ------------------------------------------------------------------------------------------
def test_item6_write_fis_into_a_missing_folder_names_it(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=r"the folder 'missing/q' does not exist"):
        write_fis(fuzzy_pid_fis(), "missing/q/x.fis")
    assert list(tmp_path.iterdir()) == []  # no folder created
