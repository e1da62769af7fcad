"""Reliability of the public API under random and hostile input (property-based, hypothesis).

Each public function below is fed wrong shapes, NaN/inf, out-of-range values, empty data and
malformed files. The property: it either works -- and then its result is finite and passes an
independent check (forward kinematics of the inverse, the trajectory's end points, the FIS's
output range, the ANFIS interpolating its data) -- or it raises one of the exceptions its
docstring documents (``ValueError`` and its subclasses ``FisFormatError``,
``UnreachableError``; ``TypeError``; ``FileNotFoundError``; ``SimulationError``), with a
non-empty message, and that exception belongs to hedgedyn's error family
(:class:`hedgedyn.HedgedynError`, issue 10 item 5). Any other exception (``AttributeError``,
``KeyError``, ``IndexError``, a CasADi ``RuntimeError``, a bare builtin ``ValueError``, ...)
or a silent NaN fails the test. Examples are bounded (``max_examples``) so that the module
stays fast.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import raises
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import hedgedyn as hd
from hedgedyn import kinematics
from hedgedyn.anfis import Anfis
from hedgedyn.control.fuzzy_pid import default_fis_path, fuzzy_pid_fis
from hedgedyn.errors import HedgedynError, NumericalError, SimulationError
from hedgedyn.fuzzy import parse_fis, read_fis
from hedgedyn.params import default_params_path, load_params
from hedgedyn.studies.perturbations import Scenario

# the builtins hedgedyn's errors also are; NumericalError: a computation that overflowed
# (e.g. an ANFIS at inputs of 1e154) is refused, never returned as NaN
DOCUMENTED = (ValueError, TypeError, FileNotFoundError, SimulationError, NumericalError)
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
junk = st.one_of(
    st.none(),
    st.text(max_size=5),
    st.booleans(),
    st.lists(st.text(max_size=2), max_size=3),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
)


def arrays(max_dims: int = 3, max_side: int = 5, elements=floats):
    return hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side),
        elements=elements,
    )


def call(fn, *args, **kwargs):
    """Run ``fn``; return its result, or None if it raised a documented exception of
    hedgedyn's error family."""
    try:
        return fn(*args, **kwargs)
    except DOCUMENTED as exc:
        assert isinstance(exc, HedgedynError), (
            f"{type(exc).__module__}.{type(exc).__name__} is not a HedgedynError: {exc}"
        )
        assert str(exc).strip(), f"{type(exc).__name__} without a message"
        return None


def assert_finite(x) -> None:
    arr = np.asarray(x, dtype=float)
    assert np.all(np.isfinite(arr)), f"non-finite result {arr!r}"


# ---------------------------------------------------------------------------- kinematics
@FAST
@given(st.one_of(arrays(), junk))
def test_forward_kinematics_hostile(q) -> None:
    T = call(kinematics.forward_kinematics, q)
    if T is None:
        return
    assert_finite(T)
    T = np.asarray(T)
    assert T.shape[-2:] == (4, 4)
    np.testing.assert_allclose(T[..., 3, :], np.broadcast_to([0, 0, 0, 1], T[..., 3, :].shape))
    R = T[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), eye, atol=1e-9)


@FAST
@given(
    st.one_of(arrays(max_dims=2, max_side=4), st.tuples(finite, finite, finite), junk),
    st.one_of(floats, junk),
    st.sampled_from(["down", "up", "sideways", None]),
)
@example([1.05, -0.30, 1.70], -math.pi / 2, "up")
def test_inverse_kinematics_hostile(position, pitch, elbow) -> None:
    q = call(kinematics.inverse_kinematics, position, pitch, elbow)
    if q is None:
        return
    assert_finite(q)
    p = np.asarray(position, dtype=float)
    fk = kinematics.forward_kinematics(q)[:3, 3]
    np.testing.assert_allclose(fk, p, atol=1e-8 * max(1.0, float(np.max(np.abs(p)))))


@FAST
@given(
    st.one_of(arrays(max_dims=1, max_side=4), finite, junk),
    st.one_of(arrays(max_dims=1, max_side=4), finite, junk),
    st.one_of(floats, junk),
)
def test_quintic_trajectory_hostile(q0, qf, tf) -> None:
    traj = call(kinematics.QuinticTrajectory, q0, qf, tf)
    if traj is None:
        return
    q, qd, _ = traj(np.array([0.0, float(tf)]))
    assert_finite(q)
    assert_finite(qd)
    np.testing.assert_allclose(q[0], np.broadcast_to(q0, q[0].shape), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(q[-1], np.broadcast_to(qf, q[-1].shape), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(qd, 0.0, atol=1e-6 * (1 + np.max(np.abs(np.asarray(qf) - q0))))


def test_quintic_huge_duration() -> None:
    with raises(ValueError):
        kinematics.QuinticTrajectory(0.0, 1.0, 1.157920892373162e77)


def test_quintic_tiny_duration() -> None:
    with raises(ValueError):
        kinematics.QuinticTrajectory(0.0, 1.0, 2.6327366543322598e-291)


# ---------------------------------------------------------------------------- fuzzy
@pytest.fixture(scope="module")
def fis():
    return fuzzy_pid_fis()


@pytest.fixture(scope="module")
def fis_text():
    return Path(default_fis_path()).read_text()


@FAST
@given(st.one_of(arrays(max_dims=2, max_side=4), junk))
def test_fis_evaluate_hostile(fis, X) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NoRuleFiredWarning is documented behaviour
        y = call(fis.evaluate, X)
    if y is None:
        return
    assert_finite(y)
    lo = np.array([v.range[0] for v in fis.outputs])
    hi = np.array([v.range[1] for v in fis.outputs])
    assert np.all(y >= lo - 1e-9) and np.all(y <= hi + 1e-9)


@st.composite
def mangled(draw, text: str):
    lines = text.splitlines()
    how = draw(st.sampled_from(["truncate", "drop", "replace", "garbage", "number"]))
    if how == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    i = draw(st.integers(0, len(lines) - 1))
    if how == "drop":
        del lines[i]
    elif how == "replace":
        lines[i] = draw(st.text(max_size=30))
    elif how == "garbage":
        lines.insert(i, draw(st.text(max_size=30)))
    else:
        tok = draw(st.sampled_from(["nan", "inf", "-1e309", "1e-320", "x", "", "[", "0 0"]))
        lines[i] = lines[i].replace("0", tok, 1) if "0" in lines[i] else lines[i] + tok
    return "\n".join(lines)


@FAST
@given(data=st.data())
def test_parse_fis_malformed(fis_text, data) -> None:
    text = data.draw(st.one_of(mangled(fis_text), st.text(max_size=200)))
    parsed = call(parse_fis, text)
    if parsed is None:
        return
    mid = [0.5 * (v.range[0] + v.range[1]) for v in parsed.inputs]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        y = call(parsed.evaluate, mid)
    if y is not None:
        assert_finite(y)


def test_read_fis_missing_and_binary(tmp_path) -> None:
    with raises(FileNotFoundError, match="none.fis"):
        read_fis(tmp_path / "none.fis")
    with raises(ValueError, match="is a directory"):
        read_fis(tmp_path)
    (tmp_path / "bin.fis").write_bytes(b"\xff\xfe\x00[System]\x80\x81")
    with raises(ValueError, match=r"bin.fis: cannot decode the file"):
        read_fis(tmp_path / "bin.fis")


# ---------------------------------------------------------------------------- ANFIS
@SLOW
@given(
    X=st.one_of(arrays(max_dims=2, max_side=6), junk),
    y=st.one_of(arrays(max_dims=2, max_side=6), junk),
)
def test_anfis_fit_predict_hostile(X, y) -> None:
    net = Anfis.grid(2, 2, [[-1.0, 1.0], [-1.0, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hist = call(net.fit, X, y, epochs=2)
    if hist is not None:
        assert_finite(net.consequents)
    p = call(net.predict, X)
    if p is not None:
        assert_finite(p)


def test_anfis_fits_clean_data() -> None:
    """The working path of the property above: 2 x 2 first-order ANFIS fits a plane exactly."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (40, 2))
    y = 0.3 * X[:, 0] - 0.7 * X[:, 1] + 0.1
    net = Anfis.grid(2, 2, [[-1.0, 1.0], [-1.0, 1.0]])
    net.fit(X, y, epochs=2)
    np.testing.assert_allclose(net.predict(X), y, atol=1e-8)


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=8), children, max_size=3)
    ),
    max_leaves=8,
)


def _anfis_dict_mutations(draw_key, value):
    d = Anfis.grid(2, 2, [[-1.0, 1.0], [-1.0, 1.0]]).to_dict()
    d[draw_key] = value
    return d


@FAST
@given(
    st.one_of(
        st.builds(
            _anfis_dict_mutations,
            st.sampled_from(
                [
                    "mf_types",
                    "mf_params",
                    "rules",
                    "consequents",
                    "input_ranges",
                    "output_range",
                    "input_names",
                    "output_name",
                    "version",
                ]
            ),
            json_values,
        ),
        st.dictionaries(st.text(max_size=8), json_values, max_size=4),
    )
)
def test_anfis_load_malformed_dict(tmp_path_factory, d) -> None:
    path = tmp_path_factory.mktemp("anfis") / "net.json"
    path.write_text(json.dumps(d))
    net = call(Anfis.load, path)
    if net is not None:
        assert_finite(net.predict(np.zeros((1, net.n_inputs))))


def test_anfis_load_json_list(tmp_path) -> None:
    (tmp_path / "net.json").write_text("[1, 2]")
    with raises(ValueError):
        Anfis.load(tmp_path / "net.json")


# ---------------------------------------------------------------------------- parameters
@pytest.fixture(scope="module")
def params_text():
    return default_params_path().read_text()


@FAST
@given(data=st.data())
def test_load_params_malformed(params_text, data, tmp_path_factory) -> None:
    lines = params_text.splitlines()
    value_lines = [i for i, s in enumerate(lines) if "value =" in s]
    i = data.draw(st.sampled_from(value_lines))
    how = data.draw(st.sampled_from(["value", "drop", "truncate", "unit", "key"]))
    if how == "value":
        new = data.draw(
            st.sampled_from(['"1.0"', "nan", "-inf", "-1.0", "0.0", "true", "[1]", "1e400"])
        )
        head, rest = lines[i].split("value = ", 1)
        lines[i] = head + "value = " + new + rest[rest.index(",") :]
    elif how == "drop":
        del lines[i]
    elif how == "unit":
        lines[i] = lines[i].replace('unit = "', 'unit = "k', 1)
    elif how == "key":
        lines[i] = "x" + lines[i]
    text = "\n".join(lines)
    if how == "truncate":
        text = text[: data.draw(st.integers(0, len(text)))]
    path = tmp_path_factory.mktemp("params") / "p.toml"
    path.write_text(text)
    p = call(load_params, path)
    if p is not None:
        for a in p.actuators:
            assert math.isfinite(a.leakage) and a.valve.rated_voltage > 0


def test_load_params_missing_file(tmp_path) -> None:
    with raises(FileNotFoundError, match="none.toml"):
        load_params(tmp_path / "none.toml")
    with raises(ValueError, match="is a directory"):
        load_params(tmp_path)


@pytest.mark.parametrize("content", [b"[supply\n", b"x = = 1\n", b"\xff\xfe[supply]\x80"])
def test_load_params_not_toml(tmp_path, content) -> None:
    (tmp_path / "p.toml").write_bytes(content)
    with raises(ValueError, match="p.toml' is not a valid TOML file"):
        load_params(tmp_path / "p.toml")


def test_quintic_trajectory_junk_angles() -> None:
    for q0 in ({}, "", "x", [object()]):
        with raises(TypeError, match="q0 and qf must be real angles"):
            kinematics.QuinticTrajectory(q0, 1.0, 1.0)


# ---------------------------------------------------------------------------- simulate
@pytest.fixture(scope="module")
def loop(arm, tuned):
    return arm, hd.paper.controller("PID", arm, tuned=tuned), hd.paper.reference("top")


@SLOW
@given(
    t_final=st.one_of(st.sampled_from([0.003, 0.0035, 0.0, -1.0, math.nan, math.inf]), junk),
    dt=st.sampled_from([1e-3, 2e-3, 0.0, math.nan]),
    x0=st.one_of(st.none(), arrays(max_dims=1, max_side=13)),
)
def test_simulate_hostile_options(loop, t_final, dt, x0) -> None:
    arm, ctrl, ref = loop
    res = call(hd.simulate, arm, ctrl, ref, t_final=t_final, dt=dt, x0=x0)
    if res is not None:
        assert_finite(res.q)
        assert_finite(res.u)


@SLOW
@given(
    value=st.sampled_from([math.nan, math.inf, -math.inf, 1e12]),
    shape=st.sampled_from([(4,), (3,), (4, 1), ()]),
    where=st.sampled_from(["measurement", "disturbance"]),
)
def test_simulate_hostile_callbacks(loop, value, shape, where) -> None:
    arm, ctrl, ref = loop
    x0 = arm.equilibrium(ref.q0)[0]
    bad = np.full(shape, value)

    def meas(t, q):
        return bad if t > 0.0015 else q

    def dist(t):
        return bad if t > 0.0015 else np.zeros(4)

    kw = {"measurement": meas} if where == "measurement" else {"disturbance": dist}
    assume(not (where == "disturbance" and value == 1e12 and shape == (4,)))  # a valid input
    res = call(hd.simulate, arm, ctrl, ref, t_final=0.004, x0=x0, **kw)
    if res is not None:
        assert_finite(res.q)
        assert_finite(res.u)


# ---------------------------------------------------------------------------- perturbations
@FAST
@given(
    st.dictionaries(
        st.sampled_from(
            [
                "case",
                "disturbance",
                "disturbance_level",
                "disturbance_frequency",
                "sensor_noise",
                "mass_scale",
                "leakage_scale",
                "offset",
                "seed",
            ]
        ),
        st.one_of(floats, junk, st.integers(-3, 3), st.sampled_from(["top", "side", "noise"])),
        max_size=4,
    )
)
def test_scenario_hostile_fields(fields) -> None:
    sc = call(Scenario, **fields)
    if sc is not None:
        assert all(math.isfinite(v) for v in sc.plant_scales)
        assert Scenario.from_dict(sc.to_dict()) == sc
