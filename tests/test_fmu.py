"""hedgedyn.fmu: the plant as an FMI 2.0 model-exchange FMU, checked by FMPy.

The oracle is an importer no one here wrote: FMPy validates the model description against
the FMI 2.0 schema and its rules (fmpy.validation.validate_fmu), and simulates the FMU with
its own CVode; the trajectory must be hedgedyn's IDAS run of the same plant and input
(hd.simulate_open_loop), both at tight tolerances.
"""

from __future__ import annotations

import ctypes
import os
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.build import build_platform_binary
from fmpy.fmi2 import FMU2Model
from fmpy.validation import validate_fmu

import hedgedyn as hd
from hedgedyn.cli import main
from hedgedyn.errors import CompilerError, InputError, InputTypeError
from hedgedyn.fmu import check_fmi_version, export_fmu, fmu_variables
from hedgedyn.pinocchio_loop import PinocchioHydraulicArm
from hedgedyn.plant import IdasOptions

#: The start of the paper's Eq. (6) (the "top" case).
Q0 = hd.paper.reference("top").q0

#: The voltage step added to the holding voltages at T_STEP (V): about 0.06-0.28 rad of
#: motion in 0.8 s, pressures inside their range.
DU = np.array([1.0, 1.5, -1.5, 1.0])
T_STEP, T_FINAL, DT = 0.2, 1.0, 0.01

#: hedgedyn's side: IDAS about 100x tighter than its defaults.
TIGHT = IdasOptions(
    reltol=1e-10,
    atol_angle=1e-12,
    atol_velocity=1e-11,
    atol_torque=1e-8,
    atol_acceleration=1e-9,
    atol_pressure=1e-4,
    max_num_steps=100_000,
)
#: FMPy's side: CVode's relative tolerance (its absolute ones: this times the nominals).
FMPY_RTOL = 1e-10


@pytest.fixture(scope="module", params=["load-pressure", "two-chamber"])
def plant(request) -> hd.HydraulicArm:
    return hd.HydraulicArm.default(cylinder_model=request.param)


@pytest.fixture(scope="module")
def fmu(plant, tmp_path_factory) -> Path:
    return export_fmu(plant, tmp_path_factory.mktemp("fmu") / "arm.fmu", q0=Q0)


def _step_input(u0: np.ndarray) -> np.ndarray:
    """The step as FMPy's input table: a repeated time is a discontinuity."""
    names = [f"u{j + 1}" for j in range(4)]
    sig = np.zeros(4, dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = [0.0, T_STEP, T_STEP, T_FINAL]
    for j, n in enumerate(names):
        sig[n] = [u0[j], u0[j], u0[j] + DU[j], u0[j] + DU[j]]
    return sig


def _fmpy_run(path: Path, u0: np.ndarray, start_values: dict | None = None) -> np.ndarray:
    out = fmpy.simulate_fmu(
        str(path),
        solver="CVode",
        relative_tolerance=FMPY_RTOL,
        output_interval=DT,
        stop_time=T_FINAL,
        input=_step_input(u0),
        start_values=start_values or {},
        output=[f"q{j + 1}" for j in range(4)],
        record_events=False,
    )
    t = out["time"]
    assert np.allclose(t, np.arange(t.size) * DT, atol=1e-9)
    return np.column_stack([out[f"q{j + 1}"] for j in range(4)])


def _hedgedyn_run(arm: hd.HydraulicArm, x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
    t = np.arange(round(T_FINAL / DT) + 1) * DT
    u = np.tile(u0, (t.size, 1))
    u[t >= T_STEP - 1e-12] += DU
    return hd.simulate_open_loop(arm, t, u, x0=x0, options=TIGHT).q


@pytest.fixture(scope="module")
def runs(plant, fmu):
    """Both nominal runs and the start: ``(q_fmpy, q_hedgedyn, x0, u0)``."""
    x0, u0 = plant.equilibrium(Q0)
    return _fmpy_run(fmu, u0), _hedgedyn_run(plant, x0, u0), x0, u0


# ---------------------------------------------------------------------------- the archive
def test_fmpy_validates_the_fmu(fmu) -> None:
    assert validate_fmu(str(fmu)) == []


def test_the_archive_holds_the_sources_and_the_linux_binary(fmu) -> None:
    names = set(zipfile.ZipFile(fmu).namelist())
    assert {
        "modelDescription.xml",
        "sources/buildDescription.xml",
        "sources/hedgedyn_arm.c",
        "sources/hedgedyn_arm_model.c",
        "sources/hedgedyn_arm_model.h",
        "binaries/linux64/hedgedyn_arm.so",
    } == names
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "2.0" and md.modelExchange is not None and md.coSimulation is None
    (config,) = md.buildConfigurations
    assert config.modelIdentifier == "hedgedyn_arm"
    assert config.sourceFileSets[0].sourceFiles == ["hedgedyn_arm.c", "hedgedyn_arm_model.c"]
    build = ET.fromstring(zipfile.ZipFile(fmu).read("sources/buildDescription.xml"))
    files = [f.get("name") for f in build.iter("SourceFile")]
    assert files == ["hedgedyn_arm.c", "hedgedyn_arm_model.c"]


def test_interface_units_and_start_values(plant, fmu) -> None:
    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    x0, u0 = plant.equilibrium(Q0)
    n = 4
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs == ["u1", "u2", "u3", "u4"]
    for j in range(n):
        assert by_name[f"u{j + 1}"].unit == "V"
        assert float(by_name[f"u{j + 1}"].start) == u0[j]  # the holding voltages, exactly
        assert float(by_name[f"q{j + 1}"].start) == Q0[j]
        assert float(by_name[f"qd{j + 1}"].start) == 0.0
        assert by_name[f"q{j + 1}"].unit == "rad" and by_name[f"qd{j + 1}"].unit == "rad/s"
    outputs = {u.variable.name for u in md.outputs}
    pressures = (
        {f"p{c}_{j + 1}" for c in (1, 2) for j in range(n)}
        if plant.cylinder_model == "two-chamber"
        else {f"pL{j + 1}" for j in range(n)}
    )
    assert (
        outputs == {f"q{j + 1}" for j in range(n)} | {f"qd{j + 1}" for j in range(n)} | pressures
    )
    assert all(by_name[p].unit == "Pa" for p in pressures)
    # the states, in the plant's layout, start at its equilibrium
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == plant.state_names
    assert [float(by_name[s].start) for s in states] == x0.tolist()
    # every plant parameter, tunable, with its value, unit and source
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    assert [v.name for v in params] == list(plant.parameter_names)
    assert all(v.variability == "tunable" for v in params)
    assert [float(v.start) for v in params] == plant.parameter_vector.tolist()
    units = {u.name for u in md.unitDefinitions}
    assert all(v.unit in units for v in md.modelVariables)
    assert all(v.description for v in params)
    sources = plant.hydraulic_params.sources
    assert sources  # the shipped defaults carry their sources
    for name, text in sources.items():
        assert text in by_name[name].description, name
    assert by_name["supply.bulk_modulus"].unit == "Pa"
    assert by_name["joint2.leakage"].unit == "m3/(s.Pa)"
    assert by_name["joint1.friction.static"].unit == "N.m"  # joint 1 is a motor
    assert by_name["joint2.friction.static"].unit == "N"  # joint 2 a cylinder
    assert by_name["link3.mass"].unit == "kg" and by_name["link3.ixx"].unit == "kg.m2"
    pa = next(u for u in md.unitDefinitions if u.name == "Pa").baseUnit
    assert (pa.kg, pa.m, pa.s) == (1, -1, -2)


# ---------------------------------------------------------------------------- the equations
def _instance(path: Path, tmp: Path) -> tuple[FMU2Model, object]:
    md = read_model_description(str(path))
    fmu = FMU2Model(
        guid=md.guid,
        unzipDirectory=extract(str(path), str(tmp)),
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="check",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    return fmu, md


def test_derivatives_and_pressures_are_the_plants(plant, fmu, tmp_path) -> None:
    inst, md = _instance(fmu, tmp_path)
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    nx = plant.n_states
    try:
        x0, u0 = plant.equilibrium(Q0)
        buf = (ctypes.c_double * nx)()
        inst.getDerivatives(buf, nx)
        assert np.max(np.abs(np.array(buf))) < 1e-6  # at rest (to the Newton iteration's 1e-13)
        rng = np.random.default_rng(1)
        scale = np.where(np.arange(nx) < 2 * plant.n_joints, 0.05, 0.02 * np.abs(x0) + 1.0)
        x = x0 + scale * rng.standard_normal(nx)
        u = u0 + rng.uniform(-2.0, 2.0, 4)
        inst.setContinuousStates((ctypes.c_double * nx)(*x), nx)
        inst.setReal([by_name[f"u{j + 1}"] for j in range(4)], u.tolist())
        inst.getDerivatives(buf, nx)
        np.testing.assert_allclose(np.array(buf), plant.rates(x, u), rtol=1e-12, atol=1e-12)
        parts = plant.unpack(x)
        if plant.cylinder_model == "two-chamber":
            names = [f"p{c}_{j + 1}" for c in (1, 2) for j in range(4)]
            want = np.concatenate([parts["p1"][0], parts["p2"][0]])
        else:
            names = [f"pL{j + 1}" for j in range(4)]
            want = parts["p_load"][0]
        got = inst.getReal([by_name[n] for n in names])
        np.testing.assert_allclose(got, want, rtol=1e-12)
    finally:
        inst.terminate()
        inst.freeInstance()


def test_a_non_finite_derivative_is_an_error_with_its_time(plant, fmu, tmp_path, capsys) -> None:
    inst, _ = _instance(fmu, tmp_path)
    nx = plant.n_states
    try:
        x = plant.equilibrium(Q0)[0]
        x[nx - 1] = np.inf  # a pressure (torque) state beyond any range
        inst.setTime(0.25)
        inst.setContinuousStates((ctypes.c_double * nx)(*x), nx)
        with pytest.raises(Exception, match="fmi2GetDerivatives"):
            inst.getDerivatives((ctypes.c_double * nx)(), nx)
        assert "is not finite at t = 0.25 s" in capsys.readouterr().out
    finally:
        inst.terminate()
        inst.freeInstance()


@pytest.mark.timeout(120)
def test_a_voltage_step_reproduces_simulate_open_loop(runs) -> None:
    q_fmpy, q_hd, _, _ = runs
    assert q_fmpy.shape == q_hd.shape == (round(T_FINAL / DT) + 1, 4)
    motion = np.abs(q_hd[-1] - q_hd[0])
    assert np.all(motion > 0.05)  # the step moves every joint
    err = np.max(np.abs(q_fmpy - q_hd))
    assert err <= 1e-6, f"max |q_fmpy - q_hedgedyn| = {err:.3g} rad"


@pytest.mark.timeout(180)
@pytest.mark.parametrize(
    ("name", "factor"), [("joint3.valve.rated_flow", "low end"), ("link3.mass", 1.3)]
)
def test_a_changed_parameter_gives_the_same_change(plant, fmu, runs, name, factor) -> None:
    q_fmpy, q_hd, x0, u0 = runs
    if factor == "low end":  # a hydraulic parameter at the low end of its declared range
        value = plant.params.ranges[name][0]
    else:
        value = plant.parameter_values()[name] * factor
    changed = plant.with_parameters({name: value})
    # both start from the nominal equilibrium: the FMU's state start values
    q_fmpy2 = _fmpy_run(fmu, u0, start_values={name: value})
    q_hd2 = _hedgedyn_run(changed, x0, u0)
    change = np.max(np.abs(q_hd2 - q_hd))
    assert change > 1e-3  # the parameter matters
    assert np.max(np.abs((q_fmpy2 - q_fmpy) - (q_hd2 - q_hd))) <= 1e-6
    assert np.max(np.abs(q_fmpy2 - q_hd2)) <= 1e-6


def test_the_fmu_refuses_a_parameter_outside_its_domain(fmu, capsys) -> None:
    # FMPy's default logger prints the FMU's messages (its experimental ``logger=`` argument
    # leaves a dangling callback in FMPy's logger proxy: a later FMU's message crashes Python)
    with pytest.raises(Exception, match="fmi2SetReal"):
        fmpy.simulate_fmu(str(fmu), stop_time=0.01, start_values={"supply.bulk_modulus": -1.0})
    assert "parameter supply.bulk_modulus must be positive, got -1" in capsys.readouterr().out
    with pytest.raises(Exception, match="fmi2SetReal"):
        fmpy.simulate_fmu(str(fmu), stop_time=0.01, start_values={"u1": float("nan")})
    assert "u1 must be finite, got nan" in capsys.readouterr().out


@pytest.mark.timeout(240)
def test_the_sources_build_with_fmpy_and_give_the_same_derivatives(tmp_path) -> None:
    # what an importer on another platform does: build the binary from sources/
    arm = hd.HydraulicArm.default()
    path = export_fmu(arm, tmp_path / "src.fmu", q0=Q0, binary=False)
    assert not any(n.startswith("binaries/") for n in zipfile.ZipFile(path).namelist())
    assert validate_fmu(str(path)) == []
    unzipped = tmp_path / "unzipped"
    extract(str(path), str(unzipped))
    try:
        build_platform_binary(str(unzipped))
    except FileNotFoundError as exc:  # no cmake program (the cmake package comes with fmpy)
        pytest.skip(f"FMPy cannot build from sources here: {exc}")
    md = read_model_description(str(unzipped))
    x0, u0 = arm.equilibrium(Q0)
    out = fmpy.simulate_fmu(
        str(unzipped),
        stop_time=0.05,
        relative_tolerance=1e-10,
        output_interval=0.01,
        start_values={"u2": u0[1] + 1.0},
        output=["q2", "qd2"],
        model_description=md,
    )
    t = np.arange(6) * 0.01
    u = np.tile(u0, (6, 1))
    u[:, 1] += 1.0
    q = hd.simulate_open_loop(arm, t, u, x0=x0, options=TIGHT).q
    np.testing.assert_allclose(out["q2"], q[:, 1], atol=1e-8)


# ---------------------------------------------------------------------------- bad input
def test_bad_options_are_refused(tmp_path, arm) -> None:
    with pytest.raises(InputError, match=r"FMI 3\.0 export is not built"):
        export_fmu(arm, tmp_path / "a.fmu", q0=Q0, fmi_version=3)
    with pytest.raises(InputError, match="fmi_version must be 2"):
        check_fmi_version("1.0")
    assert check_fmi_version(2) == check_fmi_version("2.0") == "2.0"
    with pytest.raises(InputError, match=r"must end in \.fmu"):
        export_fmu(arm, tmp_path / "a.zip", q0=Q0)
    (tmp_path / "d.fmu").mkdir()
    with pytest.raises(InputError, match="is a directory"):
        export_fmu(arm, tmp_path / "d.fmu", q0=Q0)
    with pytest.raises(InputError, match="outside its cylinder's stroke"):
        export_fmu(arm, tmp_path / "a.fmu", q0=[0.0, 3.0, -2.1, -1.1])
    with pytest.raises(InputError, match="C identifier"):
        export_fmu(arm, tmp_path / "a.fmu", q0=Q0, model_identifier="1arm")
    with pytest.raises(InputTypeError, match="HydraulicArm"):
        export_fmu("arm", tmp_path / "a.fmu", q0=Q0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="not parametric"):
        export_fmu(PinocchioHydraulicArm.from_arm(arm), tmp_path / "a.fmu", q0=Q0)
    assert [p.name for p in tmp_path.iterdir()] == ["d.fmu"]  # nothing written


def test_without_a_compiler_the_binary_is_refused_not_faked(tmp_path, arm, monkeypatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no gcc, cc or clang
    with pytest.raises(CompilerError, match="binary=False"):
        export_fmu(arm, tmp_path / "a.fmu", q0=Q0)
    assert not (tmp_path / "a.fmu").exists()
    path = export_fmu(arm, tmp_path / "src.fmu", q0=Q0, binary=False)  # needs no compiler
    assert validate_fmu(str(path)) == []


def test_the_binary_refuses_another_model_description(fmu, tmp_path, capsys) -> None:
    md = read_model_description(str(fmu))
    inst = FMU2Model(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=extract(str(fmu), str(tmp_path)),
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="wrong",
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        inst.instantiate()
    assert "GUID mismatch" in capsys.readouterr().out  # FMPy's logger prints the FMU's message
    inst.freeLibrary()


def test_variables_follow_the_value_references(arm) -> None:
    x0, u0 = arm.equilibrium(Q0)
    variables, npo = fmu_variables(arm, x0, u0)
    nx = arm.n_states
    assert npo == 4 and len(variables) == 2 * nx + 4 + 4 + len(arm.parameter_names)
    assert [v.name for v in variables[:nx]] == arm.state_names
    assert [v.derivative_of for v in variables[nx : 2 * nx]] == list(range(nx))


# ---------------------------------------------------------------------------- the command
def test_the_cli_writes_the_fmu_of_the_api(tmp_path, arm, capsys) -> None:
    out = tmp_path / "arm.fmu"  # a file in an existing folder
    assert main(["export-fmu", "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"wrote {out}: FMI 2.0 model exchange, 12 states, 134 parameters")
    assert validate_fmu(str(out)) == []
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # the output helper's permissions
    api = export_fmu(arm, tmp_path / "api.fmu", q0=Q0)
    md = zipfile.ZipFile(out).read("modelDescription.xml")
    assert md == zipfile.ZipFile(api).read("modelDescription.xml")  # same plant, same GUID


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hedgedyn: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--fmi", "3"], "FMI 3.0 export is not built"),
        (["--fmi", "1"], "fmi_version must be 2"),
        (["--params", "no_such.toml"], "no parameter file"),
        (["--cylinder-model", "two-chamber", "--valve-model", "linear"], "linear"),
    ],
)
def test_bad_cli_options_are_one_line_errors(tmp_path, capsys, extra, message) -> None:
    out = tmp_path / "arm.fmu"
    assert main(["export-fmu", "--out", str(out), *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert message in _one_error_line(captured.err)
    assert not out.exists()


def test_a_bad_cli_path_is_a_one_line_error(tmp_path, capsys) -> None:
    assert main(["export-fmu", "--out", str(tmp_path / "arm.txt")]) == 2
    assert "must end in .fmu" in _one_error_line(capsys.readouterr().err)
