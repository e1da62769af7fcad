"""Tests of hedgedyn.params: the loader, validation, provenance and physical sizing.

Oracles: the raw TOML (tomllib) for the loader; Pinocchio's gravity vector and mass matrix
from the URDF for the sizing checks (holding pressure, hydraulic natural frequency, valve flow)
along the paper's trajectories (hedgedyn.paper.reference, Eq. 6-7); the trigonometry of
Eq. (11) for the mounting errata; for the re-sourced values (issue 12) the figures quoted in
their own sources (Merritt's radial-clearance formula, the gap-seal leakage of a clearance seal).
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import FrozenInstanceError, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import raises

import hedgedyn
from hedgedyn.hydraulic import ActuatorSet
from hedgedyn.paper import reference
from hedgedyn.params import (
    CylinderParams,
    HydraulicParams,
    MotorParams,
    default_params_path,
    load_params,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
RAW = tomllib.loads(default_params_path().read_text())
PARAMS = load_params()
SOURCES = ("assumed", "Merritt", "Jelali", "Moog", "Eq. (", "ISO", "datasheet")


def _entries(table: dict, prefix: str = ""):
    for key, val in table.items():
        if isinstance(val, dict) and "value" in val:
            yield f"{prefix}{key}", val
        elif isinstance(val, dict):
            yield from _entries(val, f"{prefix}{key}.")


# --------------------------------------------------------------------------- provenance
def test_every_value_has_unit_source_and_range() -> None:
    entries = list(_entries(RAW))
    assert len(entries) > 90
    for name, e in entries:
        assert set(e) == {"value", "unit", "source", "range"}, name
        assert isinstance(e["value"], (int, float)), name
        assert e["source"].strip(), name
        assert any(s in e["source"] for s in SOURCES), f"{name}: {e['source']!r}"
        lo, hi = e["range"]
        assert lo <= e["value"] <= hi, name


def test_loader_keeps_ranges_and_sources() -> None:
    assert set(PARAMS.ranges) == set(PARAMS.names()) == {n for n, _ in _entries(RAW)}
    for name, e in _entries(RAW):
        assert PARAMS.ranges[name] == tuple(e["range"]), name
        assert PARAMS.sources[name] == e["source"], name
        assert PARAMS.value(name) == e["value"], name
    with pytest.raises(TypeError):  # a read-only mapping: Python's own error
        PARAMS.ranges["joint2.leakage"] = (0.0, 1.0)  # type: ignore[index]


def test_with_values_makes_a_validated_variant() -> None:
    v = PARAMS.with_values(
        {
            "joint2.leakage": 5e-14,
            "joint3.valve.rated_flow": 1.7e-4,
            "supply.bulk_modulus": 1.0e9,
            "joint4.friction.static": 30.0,
        }
    )
    assert v.actuators[1].leakage == 5e-14 and v.actuators[2].valve.rated_flow == 1.7e-4
    assert v.supply.bulk_modulus == 1.0e9 and v.actuators[3].friction.static == 30.0
    assert PARAMS.actuators[1].leakage == 1e-14  # the original is untouched
    assert v.ranges == PARAMS.ranges and "with_values" in v.sources["joint2.leakage"]
    assert v != PARAMS and load_params() == PARAMS
    for bad, match in (
        ({"joint2.leakge": 1.0}, "leakge"),
        ({"joint9.leakage": 1.0}, "joint9"),
        ({"pump.pressure": 1.0}, "pump"),
        ({"joint2.valve.piston_area": 1.0}, "piston_area"),
        ({"joint2.leakage": -1.0}, "leakage"),
    ):
        with raises(ValueError, match=match):
            PARAMS.with_values(bad)


def test_range_outside_or_malformed_is_rejected(tmp_path: Path) -> None:
    text = default_params_path().read_text()
    bad = text.replace("range = [850.0, 890.0]", "range = [880.0, 890.0]")
    with raises(ValueError, match=r"density = 870\.0 lies outside its declared range"):
        load_params(_write(tmp_path, bad))
    bad = text.replace("range = [850.0, 890.0]", "range = [850.0]")
    with raises(ValueError, match="density has range"):
        load_params(_write(tmp_path, bad))
    # ranges are optional in a user's file
    plain = re.sub(r", range = \[[^\]]*\]", "", text)
    assert "range =" not in plain
    assert load_params(_write(tmp_path, plain)) == PARAMS


def test_leakage_is_within_what_the_sources_support() -> None:
    """Issue 12: C_ip = 1.5e-12 (0.9 l/min at 100 bar) was a worn seal. Oracle: the gap-seal
    (clearance) leakage pi d h^3 / (12 mu l) with d = 50 mm, h = 25 um, l = 20 mm,
    mu = 0.04 Pa s (ISO VG 46 at 40 degC) bounds a sound servo cylinder's C_ip (1.0e-13)."""
    clearance = math.pi * 0.05 * (25e-6) ** 3 / (12 * 0.04 * 0.02)
    assert clearance == pytest.approx(2.56e-13, rel=1e-2)
    for j in (1, 2, 3):  # cylinders and the piston-type wrist actuator
        a = PARAMS.actuators[j]
        lo, hi = PARAMS.ranges[f"joint{j + 1}.leakage"]
        assert lo <= a.leakage <= hi <= clearance
        assert a.leakage < 1.5e-12 / 100
    # Merritt's radial-clearance k_c0 = pi r_c^2 w / (32 mu), r_c = 5 um: the shipped k_c
    v = PARAMS.actuators[1].valve
    w = v.rated_flow / (v.spool_stroke * math.sqrt(v.rated_pressure_drop / PARAMS.supply.density))
    w /= v.discharge_coefficient
    assert math.pi * (5e-6) ** 2 * w / (32 * 0.04) == pytest.approx(
        v.flow_pressure_coefficient, rel=0.02
    )


def test_dead_volumes_make_the_models_agree_at_mid_stroke() -> None:
    """2 V_0 + A L = V_t, L the stroke of Eq. (11) over the joint range (closed form)."""
    for a in PARAMS.actuators:
        if isinstance(a, CylinderParams):
            l1, l2 = a.mount_distance_1, a.mount_distance_2
            y = [
                math.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * math.cos(t + a.mount_offset))
                for t in (a.theta_min, a.theta_max)
            ]
            stroke = abs(y[1] - y[0])
            assert 2 * a.dead_volume + a.piston_area * stroke == pytest.approx(a.volume, rel=1e-3)


def test_loaded_values_equal_the_toml() -> None:
    for name, e in _entries(RAW):
        if name.startswith("supply."):
            obj, key = PARAMS.supply, name.split(".")[1]
        else:
            parts = name.split(".")
            obj = PARAMS.actuators[int(parts[0][5:]) - 1]
            for part in parts[1:-1]:
                obj = getattr(obj, part)
            key = parts[-1]
        assert getattr(obj, key) == e["value"], name


def test_default_kinds_and_package_data() -> None:
    assert default_params_path().is_file()
    assert default_params_path().parent.name == "data"
    assert [a.kind for a in PARAMS.actuators] == ["motor", "cylinder", "cylinder", "motor"]


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "p.toml"
    f.write_text(text)
    return f


def test_unknown_key_is_rejected_by_name(tmp_path: Path) -> None:
    text = default_params_path().read_text()
    bad = text.replace(
        "[joint2.valve]", '[joint2.valve]\nspool_strok = { value = 1.0, unit = "m", source = "x" }'
    )
    with raises(ValueError, match="spool_strok"):
        load_params(_write(tmp_path, bad))
    bad = text + '\n[joint7]\nkind = "motor"\n'
    with raises(ValueError, match="joint7"):
        load_params(_write(tmp_path, bad))


def test_missing_key_wrong_unit_and_empty_source_are_rejected(tmp_path: Path) -> None:
    text = default_params_path().read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("density")]
    with raises(ValueError, match="density"):
        load_params(_write(tmp_path, "\n".join(lines)))
    bad = text.replace('690000000.0, unit = "Pa"', '690000000.0, unit = "bar"')
    with raises(ValueError, match=r"bulk_modulus has unit 'bar'"):
        load_params(_write(tmp_path, bad))
    pattern = r'(density = \{ value = 870.0, unit = "kg/m\^3", source = )"[^"]*"'
    bad = re.sub(pattern, r'\1" "', text)
    with raises(ValueError, match="density has no source"):
        load_params(_write(tmp_path, bad))
    bad = text.replace('kind = "motor"', 'kind = "piston"', 1)
    with raises(ValueError, match="kind"):
        load_params(_write(tmp_path, bad))


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("where", "field", "value"),
    [
        ("supply", "bulk_modulus", 0.0),
        ("supply", "supply_pressure", -1e6),
        ("supply", "density", math.nan),
        ("joint2", "piston_area", -1e-3),
        ("joint2", "volume", 0.0),
        ("joint3", "mount_distance_1", 0.0),
        ("joint1", "displacement", 0.0),
        ("joint4", "leakage", -1e-13),
    ],
)
def test_bad_parameters_raise_naming_the_field(where: str, field: str, value: float) -> None:
    obj = PARAMS.supply if where == "supply" else PARAMS.actuators[int(where[5:]) - 1]
    with raises(ValueError, match=field):
        replace(obj, **{field: value})


def test_other_invalid_values() -> None:
    v = PARAMS.actuators[1].valve
    with raises(ValueError, match="discharge_coefficient"):
        replace(v, discharge_coefficient=1.2)
    f = PARAMS.actuators[1].friction
    with raises(ValueError, match="coulomb"):
        replace(f, coulomb=f.static + 1.0)
    with raises(TypeError, match="rated_voltage"):
        replace(v, rated_voltage="10")
    with raises(ValueError, match="theta_min"):
        replace(PARAMS.actuators[1], theta_min=2.3)
    with raises(TypeError, match="valve"):
        replace(PARAMS.actuators[1], valve=f)
    with pytest.raises(FrozenInstanceError):
        PARAMS.supply.bulk_modulus = 1.0  # type: ignore[misc]
    with raises(ValueError, match="at least one"):
        HydraulicParams(supply=PARAMS.supply, actuators=())


def test_replace_makes_a_validated_variant() -> None:
    stiff = replace(PARAMS.supply, bulk_modulus=1.4e9)
    assert stiff.bulk_modulus == 1.4e9 and PARAMS.supply.bulk_modulus == 0.69e9
    with raises(ValueError, match="tank_pressure"):
        replace(PARAMS.supply, tank_pressure=20e6)
    p2 = replace(PARAMS.actuators[1], mount_offset=0.1)
    assert isinstance(p2, CylinderParams) and p2.kind == "cylinder"


# --------------------------------------------------------------------------- Eq. (11) errata
def test_eq11_as_printed_cannot_drive_joint4_on_the_side_trajectory() -> None:
    """delta = 0: J = -L1 L2 sin(theta)/y vanishes at theta4 = 0, crossed by Eq. (7)."""
    p3 = PARAMS.actuators[2]
    assert isinstance(p3, CylinderParams)
    with raises(ValueError, match="vanish"):
        replace(p3, theta_min=-1.1, theta_max=1.1)


def test_no_mounting_of_eq11_covers_joint4_over_both_trajectories() -> None:
    """q4 spans more than pi over Eq. (6) and (7): every offset delta puts a zero of J inside."""
    t = np.linspace(0, 10, 201)
    q = np.vstack([reference(c)(t)[0] for c in ("top", "side")])
    lo, hi = q[:, 3].min(), q[:, 3].max()
    assert hi - lo > math.pi
    p3 = PARAMS.actuators[2]
    for delta in np.linspace(-math.pi, math.pi, 361):
        with raises(ValueError, match="vanish"):
            replace(p3, theta_min=lo, theta_max=hi, mount_offset=float(delta))


# --------------------------------------------------------------------------- sizing
@pytest.fixture(scope="module")
def along_trajectories() -> dict[str, np.ndarray]:
    model = pin.buildModelFromUrdf(str(hedgedyn.urdf_path()))
    data = model.createData()
    t = np.linspace(0.0, 10.0, 201)
    qs, qds, gs, ms = [], [], [], []
    for case in ("top", "side"):
        q, qd, _ = reference(case)(t)
        for k in range(len(t)):
            gs.append(pin.computeGeneralizedGravity(model, data, q[k]).copy())
            ms.append(np.diag(pin.crba(model, data, q[k])).copy())
        qs.append(q)
        qds.append(qd)
    return {"q": np.vstack(qs), "qd": np.vstack(qds), "G": np.array(gs), "Mdiag": np.array(ms)}


def test_trajectories_stay_inside_the_cylinder_ranges(along_trajectories) -> None:
    q = along_trajectories["q"]
    for j, p in enumerate(PARAMS.actuators):
        if isinstance(p, CylinderParams):
            assert p.theta_min < q[:, j].min() and q[:, j].max() < p.theta_max, f"joint{j + 1}"


def test_supply_pressure_is_realistic() -> None:
    assert 16e6 <= PARAMS.supply.supply_pressure <= 21e6


def test_holding_pressure_is_well_below_supply(along_trajectories) -> None:
    hyd = ActuatorSet.default()
    q, G = along_trajectories["q"], along_trajectories["G"]
    p_hold = np.array([hyd.holding_pressure(q[k], G[k]) for k in range(len(q))])
    assert np.max(np.abs(p_hold)) < 0.5 * PARAMS.supply.supply_pressure
    # the arm is really loaded (gravity torques from Pinocchio, not zero placeholders)
    assert np.max(np.abs(G[:, 1])) > 500.0 and np.max(np.abs(p_hold[:, 1])) > 1e6


def test_hydraulic_natural_frequency_is_well_above_the_trajectory_bandwidth(
    along_trajectories,
) -> None:
    hyd = ActuatorSet.default()
    q, M = along_trajectories["q"], along_trajectories["Mdiag"]
    f_h = np.array(
        [[a.natural_frequency(q[k, j], M[k, j]) for j, a in enumerate(hyd)] for k in range(len(q))]
    ) / (2 * np.pi)
    # The quintic's velocity has < 1e-3 of its energy above 0.5 Hz (FFT oracle) ...
    t = np.linspace(0.0, 10.0, 2001)
    _, qd, _ = reference("side")(t)
    spec = np.abs(np.fft.rfft(qd, n=16 * len(t), axis=0)) ** 2
    freq = np.fft.rfftfreq(16 * len(t), d=t[1] - t[0])
    assert np.all(spec[freq > 0.5].sum(0) < 1e-3 * spec.sum(0))
    # ... and omega_h is at least 5 Hz: ten times that.
    assert f_h.min() > 5.0


def test_valves_deliver_the_peak_flow_with_margin(along_trajectories) -> None:
    """Required A |J theta'| <= half the orifice flow at full opening and the holding pressure."""
    hyd = ActuatorSet.default(valve_model="orifice")
    q, qd, G = along_trajectories["q"], along_trajectories["qd"], along_trajectories["G"]
    for j, a in enumerate(hyd):
        need = np.abs(a.effective_area * a.jacobian(q[:, j]) * qd[:, j])
        p_hold = a.load_pressure(q[:, j], G[:, j])
        # drive in the direction of motion: the flow is reduced by the load on the metering land
        u = a.params.valve.rated_voltage * a.orientation * np.sign(a.jacobian(q[:, j]) * qd[:, j])
        avail = np.abs(a.valve.flow(u, p_hold))
        assert np.all(need <= 0.5 * avail), f"joint{j + 1}"


def test_reflected_piston_mass_is_small_against_the_link_inertia(along_trajectories) -> None:
    hyd = ActuatorSet.default()
    q, M = along_trajectories["q"], along_trajectories["Mdiag"]
    ratio = np.array([hyd.reflected_inertia(q[k]) for k in range(len(q))]) / M
    assert np.all(ratio < 0.01) and np.all(ratio > 0)


# --------------------------------------------------------------------------- docs page
def test_parameter_page_shows_the_toml_values() -> None:
    page = (ROOT / "docs" / "theory" / "parameters.rst").read_text()
    for name, e in _entries(RAW):
        m = re.search(rf"``{re.escape(name)}``\s*\n\s*- ([^\n]+)", page)
        assert m, f"{name} missing from docs/theory/parameters.rst"
        assert float(m.group(1).strip()) == e["value"], name


def test_motor_params_have_no_mounting() -> None:
    assert isinstance(PARAMS.actuators[0], MotorParams)
    assert not hasattr(PARAMS.actuators[0], "mount_offset")


def test_wheel_ships_the_default_parameters(tmp_path: Path) -> None:
    import zipfile

    from hatchling.builders.wheel import WheelBuilder

    builder = WheelBuilder(str(ROOT))
    wheel = next(iter(builder.build(directory=str(tmp_path), versions=["standard"])))
    assert "hedgedyn/data/default_params.toml" in zipfile.ZipFile(wheel).namelist()


def test_symbolic_params_put_symbols_in_every_numeric_field() -> None:
    import casadi as ca

    from hedgedyn.params import symbolic_params

    hp = load_params()
    names = hp.names()
    syms = ca.SX.sym("theta", len(names))
    sym = symbolic_params(hp, dict(zip(names, ca.vertsplit(syms), strict=True)))
    assert str(sym.supply.bulk_modulus) == f"theta_{names.index('supply.bulk_modulus')}"
    k = names.index("joint3.valve.rated_flow")
    assert str(sym.actuators[2].valve.rated_flow) == f"theta_{k}"
    # a name not given keeps the template's number; the template is untouched
    partial = symbolic_params(hp, {"supply.density": ca.SX.sym("rho")})
    assert partial.supply.bulk_modulus == hp.supply.bulk_modulus
    assert str(partial.supply.density) == "rho" and hp.supply.density == 870.0


def test_load_params_reads_a_file_again_only_when_it_changed(tmp_path) -> None:
    from hedgedyn.params import default_params_path

    assert load_params() is load_params()  # parsed once
    f = tmp_path / "p.toml"
    text = default_params_path().read_text()
    f.write_text(text)
    first = load_params(f)
    assert load_params(f) is first
    f.write_text(text.replace("value = 870.0", "value = 880.0", 1))  # the oil density
    second = load_params(f)
    assert second.supply.density == 880.0 and first.supply.density == 870.0


# ---------------------------------------------------------------------------- issue 21, item 7
@pytest.mark.parametrize("value", [0.3e9, 1e30])
def test_item7_with_values_applies_the_range_rule_of_the_toml_loader(value, tmp_path) -> None:
    from hedgedyn.errors import HedgedynWarning, InputError

    # the oracle: the same value in a parameter file, refused by the loader
    text = default_params_path().read_text()
    line = next(x for x in text.splitlines() if x.startswith("bulk_modulus = "))
    edited = text.replace(line, line.replace("value = 690000000.0", f"value = {value!r}"))
    assert edited != text
    path = _write(tmp_path, edited)
    with raises(InputError, match="outside its declared range") as from_file:
        load_params(path)
    with raises(InputError, match="outside its declared range") as from_api:
        PARAMS.with_values({"supply.bulk_modulus": value})
    assert str(from_api.value) == str(from_file.value)  # one rule, one message
    assert "supply.bulk_modulus" in str(from_api.value) and "[500000000.0, 1400000000.0]" in str(
        from_api.value
    )
    # accepted with a warning on explicit request, on both routes alike
    with pytest.warns(HedgedynWarning, match="outside its declared range"):
        lenient = PARAMS.with_values({"supply.bulk_modulus": value}, outside_range="warn")
    with pytest.warns(HedgedynWarning, match="outside its declared range"):
        from_file_lenient = load_params(path, outside_range="warn")
    assert lenient.supply.bulk_modulus == from_file_lenient.supply.bulk_modulus == value
    with raises(InputError, match="outside_range must be"):
        PARAMS.with_values({"supply.bulk_modulus": 1e9}, outside_range="ignore")  # type: ignore
    # the range's own ends are inside it; a hand-built set (no ranges) has only field checks
    assert PARAMS.with_values({"supply.bulk_modulus": 5e8}).supply.bulk_modulus == 5e8
    bare = HydraulicParams(supply=PARAMS.supply, actuators=PARAMS.actuators)
    assert bare.with_values({"supply.bulk_modulus": value}).supply.bulk_modulus == value
