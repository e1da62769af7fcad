"""The plant as a Functional Mock-up Unit: FMI 2.0 model exchange, C sources included.

:func:`hedgedyn.export_fmu` writes the explicit ODE of a :class:`~hedgedyn.plant.HydraulicArm`,
:math:`\\dot x = f(x, u, \\theta)` (:attr:`~hedgedyn.plant.HydraulicArm.rates_function`,
with the parameters as an input: the algebraic equation of the accelerations is solved inside
it), as an FMU that any FMI 2.0 importer can simulate with its own integrator:

* **states** the plant's state ``q1..q4`` (rad), ``qd1..qd4`` (rad/s) and ``tau1..tau4``
  (N m, the pressure torques of the load-pressure model) or ``p1_1..p1_4``, ``p2_1..p2_4``
  (Pa, the chamber pressures of the two-chamber model), started at rest at a given ``q0``
  (:meth:`~hedgedyn.plant.HydraulicArm.equilibrium`);
* **inputs** ``u1..u4``: the valve voltages (V), started at the holding voltages;
* **outputs** ``q1..q4``, ``qd1..qd4`` and the pressures: the load pressures ``pL1..pL4``
  (Pa) or the chamber pressures ``p1_j``, ``p2_j``;
* **parameters** every entry of :attr:`~hedgedyn.plant.HydraulicArm.parameter_names`
  (``supply.bulk_modulus``, ``joint2.valve.rated_flow``, ``link3.mass`` ...) as a tunable
  parameter with its SI unit, its sign constraint (checked by the FMU when it is set) and
  its source as description.

The FMU holds the CasADi-generated C of :math:`f` and the pressures, a small FMI 2.0 wrapper
(``sources/``, listed in ``buildDescription.xml`` and in the model description's
``SourceFiles``) and, built here with the system's C compiler, the Linux x86-64 binary
(``binaries/linux64``); another platform's importer (or ``fmpy`` with a compiler) builds it
from the sources. The disturbance torque is zero inside the FMU.

Why an own wrapper and not CasADi's ``DaeBuilder.export_fmu``: in CasADi 3.8 that writes FMI
3.0 only and is marked experimental; FMI 2.0 model exchange is the version that the FMU import
of Simulink and of OpenModelica document, and the wrapper is small because the plant is an
explicit ODE without events. ``fmi_version=3`` is refused with that reason.
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any
from xml.etree import ElementTree as ET

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from hedgedyn._io import atomic_write, check_output_path
from hedgedyn._jit import c_compiler
from hedgedyn._version import __version__
from hedgedyn.errors import CompilerError, InputError, InputTypeError
from hedgedyn.plant import HydraulicArm

__all__ = ["FMI_VERSIONS", "FmuVariable", "check_fmi_version", "export_fmu", "fmu_variables"]

#: FMI versions :func:`hedgedyn.export_fmu` writes.
FMI_VERSIONS: tuple[str, ...] = ("2.0",)

#: Units of the project's unit strings in Modelica syntax (what FMI tools parse), with their SI
#: base-unit exponents (kg, m, s, A, rad).
_UNITS: dict[str, tuple[str, dict[str, int]]] = {
    "1": ("1", {}),
    "rad": ("rad", {"rad": 1}),
    "rad/s": ("rad/s", {"rad": 1, "s": -1}),
    "rad/s^2": ("rad/s2", {"rad": 1, "s": -2}),
    "V": ("V", {"kg": 1, "m": 2, "s": -3, "A": -1}),
    "Pa": ("Pa", {"kg": 1, "m": -1, "s": -2}),
    "Pa/s": ("Pa/s", {"kg": 1, "m": -1, "s": -3}),
    "N": ("N", {"kg": 1, "m": 1, "s": -2}),
    "N m": ("N.m", {"kg": 1, "m": 2, "s": -2}),
    "N m/s": ("N.m/s", {"kg": 1, "m": 2, "s": -3}),
    "N s/m": ("N.s/m", {"kg": 1, "s": -1}),
    "N m s/rad": ("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}),
    "m": ("m", {"m": 1}),
    "m/s": ("m/s", {"m": 1, "s": -1}),
    "m^2": ("m2", {"m": 2}),
    "m^3": ("m3", {"m": 3}),
    "m^3/s": ("m3/s", {"m": 3, "s": -1}),
    "m^3/rad": ("m3/rad", {"m": 3, "rad": -1}),
    "m^3/(s Pa)": ("m3/(s.Pa)", {"kg": -1, "m": 4, "s": 1}),
    "kg": ("kg", {"kg": 1}),
    "kg/m^3": ("kg/m3", {"kg": 1, "m": -3}),
    "kg m^2": ("kg.m2", {"kg": 1, "m": 2}),
}

#: Inertial parameters (:data:`hedgedyn.dynamics.INERTIAL_FIELDS`): unit, sign, description.
_INERTIAL: dict[str, tuple[str, str, str]] = {
    "mass": ("kg", "positive", "mass"),
    "com_x": ("m", "any", "x of the centre of mass in the joint frame"),
    "com_y": ("m", "any", "y of the centre of mass in the joint frame"),
    "com_z": ("m", "any", "z of the centre of mass in the joint frame"),
    "ixx": ("kg m^2", "positive", "rotational inertia Ixx about the centre of mass"),
    "ixy": ("kg m^2", "any", "product of inertia Ixy about the centre of mass"),
    "ixz": ("kg m^2", "any", "product of inertia Ixz about the centre of mass"),
    "iyy": ("kg m^2", "positive", "rotational inertia Iyy about the centre of mass"),
    "iyz": ("kg m^2", "any", "product of inertia Iyz about the centre of mass"),
    "izz": ("kg m^2", "positive", "rotational inertia Izz about the centre of mass"),
}

#: Nominal magnitudes of the states by unit (an importer's integrator scales its absolute
#: tolerances by them: FMPy's CVode uses relative tolerance x nominal).
_NOMINAL = {"rad": 1.0, "rad/s": 1.0, "N m": 100.0, "Pa": 1e6}

_SIGN_CODE = {"positive": 1, "nonnegative": 0, "any": -1}

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,62}")


@dataclass(frozen=True, slots=True)
class FmuVariable:
    """One Real variable of the FMU, in value-reference order (:func:`fmu_variables`)."""

    name: str
    """Variable name (``"q1"``, ``"der(q1)"``, ``"u1"``, ``"pL1"``, ``"joint2.leakage"``)."""
    causality: str
    """FMI causality: ``"output"``, ``"local"``, ``"input"`` or ``"parameter"``."""
    unit: str
    """Unit in the project's notation (``"N m"``, ``"m^3/(s Pa)"``)."""
    description: str
    """What it is (for a parameter: its source)."""
    start: float | None
    """Start value (None for a calculated variable)."""
    sign: str = "any"
    """``"positive"``, ``"nonnegative"`` or ``"any"`` (parameters)."""
    derivative_of: int | None = None
    """For a derivative: the value reference of its state."""


def _hydraulic_meta(arm: HydraulicArm, name: str) -> tuple[str, str, str]:
    """Unit, sign and description of the hydraulic parameter ``name`` (dotted)."""
    hp = arm.hydraulic_params
    head, *path = name.split(".")
    obj: Any = hp.supply if head == "supply" else hp.actuators[int(head[5:]) - 1]
    kind = "cylinder" if hasattr(obj, "piston_area") else "motor"
    for part in path[:-1]:
        obj = getattr(obj, part)
    meta = next(f.metadata for f in fields(obj) if f.name == path[-1])
    units = meta["unit"].split(" | ")
    # friction in actuator coordinates: N, m/s for a cylinder; N m, rad/s for a motor
    unit = units[0] if len(units) == 1 or kind == "cylinder" else units[1]
    source = hp.sources.get(name, "")
    what = f"{meta['symbol']} ({path[-1].replace('_', ' ')})"
    return unit, meta["sign"], f"{what}: {source}" if source else what


def fmu_variables(
    arm: HydraulicArm, x0: ArrayLike, u0: ArrayLike
) -> tuple[list[FmuVariable], int]:
    """The Real variables of the FMU of ``arm`` started at ``(x0, u0)``, in value-reference
    order, and the number of calculated pressure outputs (``pL1..pL4``: 4 for the
    load-pressure model, 0 for the two-chamber model, whose pressures are states).

    Value references: states ``[0, nx)``, their derivatives ``[nx, 2 nx)``, inputs, calculated
    outputs, then the parameters in the order of :attr:`HydraulicArm.parameter_names`.
    """
    n = arm.n_joints
    xs, us = np.asarray(x0, dtype=float), np.asarray(u0, dtype=float)
    two = arm.actuators.n_hydraulic_states == 2
    out: list[FmuVariable] = []
    kinds: list[tuple[str, str, str, str]] = []  # name, causality, unit, description
    for j in range(n):
        kinds.append((f"q{j + 1}", "output", "rad", f"angle of joint {j + 1}"))
    for j in range(n):
        kinds.append((f"qd{j + 1}", "output", "rad/s", f"angular velocity of joint {j + 1}"))
    if two:
        for c in (1, 2):
            for j in range(n):
                text = f"pressure of chamber {c} of actuator {j + 1} (gauge)"
                kinds.append((f"p{c}_{j + 1}", "output", "Pa", text))
    else:
        for j in range(n):
            text = f"pressure torque J A P_L of actuator {j + 1} at joint {j + 1}"
            kinds.append((f"tau{j + 1}", "local", "N m", text))
    rate_unit = {"rad": "rad/s", "rad/s": "rad/s^2", "N m": "N m/s", "Pa": "Pa/s"}
    for k, (name, causality, unit, text) in enumerate(kinds):
        out.append(FmuVariable(name, causality, unit, text, float(xs[k])))
    for k, (name, _, unit, text) in enumerate(kinds):
        out.append(
            FmuVariable(
                f"der({name})", "local", rate_unit[unit], f"rate of {text}", None, derivative_of=k
            )
        )
    for j in range(n):
        text = f"voltage of the servo valve of joint {j + 1} (start: the holding voltage)"
        out.append(FmuVariable(f"u{j + 1}", "input", "V", text, float(us[j])))
    npo = 0 if two else n
    for j in range(npo):
        act = arm.actuators.actuators[j]
        form = "tau/(J A)" if act.kind == "cylinder" else "tau/D_m"
        text = f"load pressure P_L = {form} of actuator {j + 1} ({act.kind})"
        out.append(FmuVariable(f"pL{j + 1}", "output", "Pa", text, None))
    inertial = set(arm.structure.inertial_names)
    source = repr(arm.rigid_body)
    for name, value in zip(arm.parameter_names, arm.parameter_vector.tolist(), strict=True):
        if name in inertial:
            link, field_name = name.split(".", 1)
            unit, sign, what = _INERTIAL[field_name]
            desc = f"{what} of {link}, in the joint frame (from {source})"
        else:
            unit, sign, desc = _hydraulic_meta(arm, name)
        out.append(FmuVariable(name, "parameter", unit, desc, float(value), sign=sign))
    return out, npo


def _model_function(arm: HydraulicArm, name: str, npo: int) -> ca.Function:
    """``name(x, u, theta) -> (xdot, pressures)``: the rates with zero disturbance and the
    calculated pressure outputs (empty when the pressures are states)."""
    st = arm.structure
    n = arm.n_joints
    x = ca.SX.sym("x", arm.n_states)
    u = ca.SX.sym("u", n)
    th = ca.SX.sym("theta", st.n_parameters)
    xdot = st.rates(x, u, ca.DM.zeros(n), th)
    pres = st.pressures(x, th) if npo else ca.SX(0, 1)
    return ca.Function(
        name,
        [x, u, th],
        [ca.densify(xdot), ca.densify(pres)],
        ["x", "u", "theta"],
        ["xdot", "pressures"],
    )


def _xml_number(v: float) -> str:
    return repr(float(v))


def _model_description(
    arm: HydraulicArm,
    variables: list[FmuVariable],
    identifier: str,
    sources: list[str],
    guid: str,
) -> str:
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": identifier,
            "guid": guid,
            "description": (
                f"hedgedyn hydraulic arm ({arm.cylinder_model} cylinder model, "
                f"{arm.actuators.actuators[0].valve.model} valve), the explicit ODE of its "
                "coupled rigid-body and hydraulic dynamics; SI units"
            ),
            "generationTool": f"hedgedyn {__version__} (CasADi {ca.__version__})",
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    me = ET.SubElement(
        root,
        "ModelExchange",
        {
            "modelIdentifier": identifier,
            "needsExecutionTool": "false",
            "completedIntegratorStepNotNeeded": "true",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "false",
            "canSerializeFMUstate": "false",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(me, "SourceFiles")
    for s in sources:
        ET.SubElement(files, "File", {"name": s})
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted({v.unit for v in variables}, key=lambda u: _UNITS[u][0]):
        modelica, base = _UNITS[unit]
        el = ET.SubElement(units, "Unit", {"name": modelica})
        ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in base.items()})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "1.0"})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attrs = {
            "name": v.name,
            "valueReference": str(vr),
            "description": v.description,
            "causality": v.causality,
        }
        if v.causality == "parameter":
            attrs.update(variability="tunable", initial="exact")
        else:
            attrs.update(
                variability="continuous",
                **(
                    {}
                    if v.causality == "input"
                    else {"initial": "calculated" if v.start is None else "exact"}
                ),
            )
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real: dict[str, str] = {"unit": _UNITS[v.unit][0]}
        if v.start is not None:
            real["start"] = _xml_number(v.start)
        if v.derivative_of is not None:
            real["derivative"] = str(v.derivative_of + 1)
        if v.sign in ("positive", "nonnegative"):
            real["min"] = "0.0"
        if v.unit in _NOMINAL and v.causality != "parameter" and v.derivative_of is None:
            real["nominal"] = _xml_number(_nominal(v))
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(ms, "Outputs")
    for vr, v in enumerate(variables):
        if v.causality == "output":
            ET.SubElement(outputs, "Unknown", {"index": str(vr + 1)})
    ders = ET.SubElement(ms, "Derivatives")
    for vr, v in enumerate(variables):
        if v.derivative_of is not None:
            ET.SubElement(ders, "Unknown", {"index": str(vr + 1)})
    initial = ET.SubElement(ms, "InitialUnknowns")
    for vr, v in enumerate(variables):
        if v.start is None:
            ET.SubElement(initial, "Unknown", {"index": str(vr + 1)})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def _nominal(v: FmuVariable) -> float:
    return max(_NOMINAL[v.unit], abs(float(v.start or 0.0)))


def _build_description(identifier: str, sources: list[str]) -> str:
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "2.0"})
    cfg = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": identifier})
    fs = ET.SubElement(cfg, "SourceFileSet", {"language": "C99"})
    for s in sources:
        ET.SubElement(fs, "SourceFile", {"name": s})
    ET.SubElement(cfg, "Library", {"name": "m"})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def _c_array(values: list[str], per_line: int = 4) -> str:
    rows = [", ".join(values[i : i + per_line]) for i in range(0, len(values), per_line)]
    return ",\n".join(f"    {r}" for r in rows)


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _wrapper_source(
    identifier: str,
    function: str,
    variables: list[FmuVariable],
    nx: int,
    nu: int,
    npo: int,
    guid: str,
) -> str:
    template = resources.files("hedgedyn").joinpath("data", "fmi2_wrapper.c.in").read_text()
    params = [v for v in variables if v.causality == "parameter"]
    return Template(template).substitute(
        model_identifier=identifier,
        version=__version__,
        function=function,
        nx=nx,
        nu=nu,
        npo=npo,
        nth=len(params),
        guid=guid,
        start=_c_array([repr(float(v.start or 0.0)) for v in variables]),
        nominal=_c_array([repr(_nominal(v)) for v in variables[:nx]]),
        sign=_c_array([str(_SIGN_CODE[v.sign]) for v in params], per_line=16),
        names=_c_array([_c_string(v.name) for v in variables], per_line=6),
    )


def _platform_dir() -> str:
    """FMI 2.0's binaries folder of this machine; only Linux x86-64 is built."""
    system, machine = platform.system(), platform.machine().lower()
    if system == "Linux" and machine in ("x86_64", "amd64"):
        return "linux64"
    raise InputError(
        f"export_fmu builds the binary for Linux x86-64 only, not for {system} {machine}: "
        "pass binary=False for an FMU with the C sources alone (its importer builds them)"
    )


def _compile(tmp: Path, identifier: str, sources: list[str]) -> bytes:
    cc = c_compiler()
    if cc is None:
        raise CompilerError(
            "no C compiler (gcc, cc or clang) on the PATH to build the FMU's binary: install "
            "one, or pass binary=False for an FMU with the C sources alone"
        )
    lib = tmp / f"{identifier}.so"
    # not hedgedyn._jit.JIT_FLAGS: with -ffinite-math-only the wrapper's isfinite checks of the
    # derivatives and of the values set could be compiled away
    cmd = [cc, "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-o", str(lib)]
    cmd += [str(tmp / s) for s in sources] + ["-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CompilerError(
            f"compiling the FMU {identifier} failed: {proc.stderr.strip()[-2000:]}"
        )
    return lib.read_bytes()


def check_fmi_version(fmi_version: object) -> str:
    """``"2.0"`` for ``2``, ``"2"`` or ``"2.0"``; an :class:`~hedgedyn.errors.InputError`
    otherwise (FMI 3.0: not built, with the reason)."""
    text = str(fmi_version).strip()
    if text in ("2", "2.0"):
        return "2.0"
    if text in ("3", "3.0"):
        raise InputError(
            "FMI 3.0 export is not built: hedgedyn writes FMI 2.0 model exchange only "
            "(fmi_version=2, --fmi 2)"
        )
    raise InputError(f"fmi_version must be 2 (FMI 2.0), got {fmi_version!r}")


def export_fmu(
    plant: HydraulicArm,
    path: str | os.PathLike[str],
    *,
    q0: ArrayLike,
    fmi_version: int | str = 2,
    model_identifier: str = "hedgedyn_arm",
    binary: bool = True,
) -> Path:
    """Write ``plant`` as an FMI 2.0 model-exchange FMU (see the module docstring).

    Parameters
    ----------
    plant : HydraulicArm
        A parametric arm (its rigid body the symbolic twin: not Pinocchio in the loop).
    path : str or os.PathLike
        The ``.fmu`` file to write (atomically; its folder is created if needed).
    q0 : array_like, shape (n_joints,)
        Joint angles (rad) at which the FMU starts at rest: the states' start values are
        :meth:`HydraulicArm.equilibrium` there, the inputs' start values its holding voltages
        (e.g. ``hd.paper.reference("top").q0``, the start of the paper's Eq. 6).
    fmi_version : {2}
        FMI version; 3 is refused (not built).
    model_identifier : str
        C identifier of the FMU (its binary's and C file's name), default ``"hedgedyn_arm"``.
    binary : bool
        Build and include the Linux x86-64 binary (default; needs a C compiler). False: the C
        sources alone, which an importer builds for its platform.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    hedgedyn.errors.InputError
        On an FMI version other than 2, a path that is not a writable ``.fmu`` file, a bad
        identifier or ``q0`` (also one at which the arm cannot be held), a non-parametric
        plant, or a platform other than Linux x86-64 with ``binary=True``.
    hedgedyn.errors.InputTypeError
        If ``plant`` is not a :class:`HydraulicArm`.
    hedgedyn.errors.CompilerError
        If there is no C compiler or it fails.
    """
    check_fmi_version(fmi_version)
    if not isinstance(plant, HydraulicArm):
        raise InputTypeError(f"plant must be a HydraulicArm, got {type(plant).__name__}")
    if not plant.parametric:
        raise InputError(
            f"{type(plant).__name__} is not parametric (its rigid body is not the symbolic "
            "twin), so it has no C code to export: export the HydraulicArm it was made from"
        )
    if not (isinstance(model_identifier, str) and _IDENTIFIER.fullmatch(model_identifier)):
        raise InputError(
            f"model_identifier must be a C identifier of at most 63 characters, got "
            f"{model_identifier!r}"
        )
    target = Path(path)
    if target.suffix.lower() != ".fmu":
        raise InputError(f"FMU file {str(target)!r} must end in .fmu")
    check_output_path(target, what="FMU file")
    platform_dir = _platform_dir() if binary else None
    x0, u0 = plant.equilibrium(q0)
    variables, npo = fmu_variables(plant, x0, u0)
    function = f"{model_identifier}_model"
    fn = _model_function(plant, function, npo)
    gen = ca.CodeGenerator(f"{function}.c", {"with_header": True})
    gen.add(fn)
    sources = [f"{model_identifier}.c", f"{function}.c"]
    with tempfile.TemporaryDirectory(prefix="hedgedyn_fmu_") as tmp_name:
        tmp = Path(tmp_name)
        gen.generate(str(tmp) + os.sep)
        model_c = (tmp / f"{function}.c").read_text()
        model_h = (tmp / f"{function}.h").read_text()
        # the GUID names this model: its equations, start values and interface
        digest = hashlib.sha256(
            "\n".join([model_c, repr([(v.name, v.unit, v.start) for v in variables])]).encode()
        ).hexdigest()
        guid = (
            "{"
            + "-".join((digest[:8], digest[8:12], digest[12:16], digest[16:20], digest[20:32]))
            + "}"
        )
        wrapper = _wrapper_source(
            model_identifier, function, variables, plant.n_states, plant.n_joints, npo, guid
        )
        (tmp / sources[0]).write_text(wrapper)
        files: dict[str, bytes] = {
            "modelDescription.xml": _model_description(
                plant, variables, model_identifier, sources, guid
            ).encode(),
            f"sources/{sources[0]}": wrapper.encode(),
            f"sources/{sources[1]}": model_c.encode(),
            f"sources/{function}.h": model_h.encode(),
            "sources/buildDescription.xml": _build_description(model_identifier, sources).encode(),
        }
        if platform_dir is not None:
            lib = _compile(tmp, model_identifier, sources)
            files[f"binaries/{platform_dir}/{model_identifier}.so"] = lib

    def write(tmp_file: Path) -> None:
        with zipfile.ZipFile(tmp_file, "w", zipfile.ZIP_DEFLATED) as zf:
            for name, data in files.items():
                info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, data)

    return atomic_write(target, write)
