"""Controller spec files: the strict schema, the dynamic rules on load, and property-based tests.

Every input here must end in a spec or in an :class:`EhatrackError` that names
the key; nothing may be accepted silently, nothing may raise anything else.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ehatrack.design.api import DesignParams, design, design_all
from ehatrack.errors import EhatrackError
from ehatrack.spec.controller_spec import ControllerSpec, Limits
from ehatrack.spec.dynamics import observer_error_poles, state_loop_poles
from ehatrack.spec.files import load_spec, save_spec
from ehatrack.spec.schema import SPEC_SCHEMA


def _budget(share: float) -> int:
    """Examples for a test: ``share`` of the profile's budget (100 in `make test`, 1000 in CI)."""
    return max(5, int(settings.default.max_examples * share))


SPECS = {
    **design_all(),
    "DOB": design(None, "dsmc", DesignParams(disturbance_noise=0.01), "DSMC+DOB"),
    "BL": design(None, "dsmc", DesignParams(switching="boundary", boundary=2.0), "DSMC-BL"),
    "POW": design(None, "dsmc", DesignParams(switching="power", exponent=0.5), "DSMC-PR"),
    "ZPID": design(None, "pid", DesignParams(pid="classic"), "PID-ZN"),
}
DOCS = {k: v.to_dict() for k, v in SPECS.items()}


def _same(a: ControllerSpec, b: ControllerSpec) -> bool:
    """Same controller: the same words and the same C numbers."""
    words = ("name", "kind", "ts", "observer_kind", "switching", "ff_method", "limits")
    if any(getattr(a, w) != getattr(b, w) for w in words):
        return False
    na, nb = a.config_numbers(), b.config_numbers()
    return na.keys() == nb.keys() and all(np.array_equal(na[k], nb[k]) for k in na)


def _load(d, source="s.toml"):
    return ControllerSpec.from_dict(d, source)


def _mutated(which, change):
    d = copy.deepcopy(DOCS[which])
    change(d)
    return d


# --- the examples and their neighbours -----------------------------------------------
@pytest.mark.parametrize(
    "which,change,fragment",
    [
        ("DSMC", lambda d: d["law"].update(swiching=d["law"].pop("switching")), "did you mean law.switching"),
        ("DSMC", lambda d: d.update(feedforwrd=d.pop("feedforward")), "did you mean [feedforward]"),
        ("DSMC", lambda d: d["law"].update(cc=d["law"].pop("c")), "did you mean law.c?"),
        ("DSMC", lambda d: d["limits"].update(u_max=True), "limits.u_max must be a number (V), got true"),
        ("DSMC", lambda d: d["limits"].update(u_max="10"), "write it without quotes"),
        ("DSMC", lambda d: d.update(controller=5), "[controller] must be a table"),
        ("DSMC", lambda d: d["controller"].update(ts=10**400), "beyond the range of a double"),
        ("DSMC", lambda d: d["controller"].update(ts=float("nan")), "controller.ts must be a finite number"),
        ("DSMC", lambda d: d["feedforward"].update(a=[1.0, -2.0]), "feedforward filter is unstable"),
        ("DSMC", lambda d: d["law"].update(k=[5.0, 1.0, 1.0]), "loop is unstable on the spec's own model"),
        ("LQR", lambda d: d["law"].update(k=[0.7, -0.46, 0.08]), "gives unit tracking gain at DC, this one"),
        ("DSMC", lambda d: d["feedforward"].update(b=[1e300, 1e300], a=[1.0]), "unit tracking gain"),
        ("DSMC", lambda d: d["feedforward"].update(a=[1e-300, 1e300]), "feedforward.a: the numbers overflow"),
        ("LQR", lambda d: d["observer"].update(gain=[0.0, 0.0, 0.0]), "observer error dynamics"),
        ("LQR", lambda d: d["model"].update(den=[1.0, -3.0, 1.0, 0.2]), "law.k: the loop is unstable"),
        ("DOB", lambda d: d["observer"].update(gain=[*d["observer"]["gain"][:3], 0.0]), "with the disturbance state"),
        ("BL", lambda d: d["law"].update(boundary=0.01), "law.boundary = 0.01 is too thin"),
        ("POW", lambda d: d["law"].update(boundary=1.5), "power-rate exponent"),
        ("DSMC", lambda d: d["model"].update(num=[0.0, [1.0, 2.0], 3.0]), "flat list"),
        ("DSMC", lambda d: d["law"].update(switching="Sign"), 'did you mean "sign"'),
        ("DSMC", lambda d: d["law"].update(boundary=2.0), "no effect with switching = 'sign'"),
        ("LQR", lambda d: d["law"].update(k_sw=1.0), "no effect with switching = 'none'"),
        ("DSMC", lambda d: d["law"].update(c=[0.0, 0.0, 0.0]), "needs a sliding surface"),
        ("PID", lambda d: d.update(law={"k": [1.0]}), "[law] is not used by a controller of kind = 'pid'"),
        ("PID", lambda d: d["controller"].update(kp=1.0), "kp belongs in [pid]"),
        ("PID", lambda d: d["pid"].update(kp=50.0), "PID loop is unstable"),
        ("PID", lambda d: d["pid"].update(kp=-0.5), "PID loop is unstable"),
        ("PID", lambda d: d["pid"].update(alpha=1.0), "pid.alpha = 1 is outside"),
        ("DSMC", lambda d: d.update(name="x"), "name belongs in [controller]"),
        ("DSMC", lambda d: d["feedforward"].update(preview=17), "EHA_MAX_PREVIEW"),
        ("DSMC", lambda d: d["feedforward"].update(b=[0.1] * 25), "EHA_MAX_FF_COEFS"),
        ("DSMC", lambda d: d["model"].update(den=[1.0] + [0.0] * 12), "model order 1 to 8"),
        ("DSMC", lambda d: d["controller"].update(name="a\nb"), "control character"),
        ("DSMC", lambda d: d["controller"].update(name="x" * 65), "1 to 64 characters"),
        ("DSMC", lambda d: d["limits"].update(u_fault=20.0), "limits.u_fault = 20 V is outside"),
        ("DSMC", lambda d: d["limits"].update(u_min=5.0, u_max=1.0), "u_min (5 V) must be below u_max"),
        ("DSMC", lambda d: d["limits"].update(y_min=100.0, y_max=10.0), "y_min (100 mm) must be below y_max"),
        ("DSMC", lambda d: d["observer"].update(disturbance=1), "must be true or false"),
        ("DSMC", lambda d: d["controller"].update(kind="pid"), "not used by a controller of kind = 'pid'"),
        ("DSMC", lambda d: d.pop("model"), "needs its design [model]"),
        ("DSMC", lambda d: d.pop("law"), "needs its [law] table"),
        ("DSMC", lambda d: d["feedforward"].update(a=[0.0, 1.0]), "a[0] must be non-zero"),
        ("DSMC", lambda d: d["feedforward"].update(a=[1.0, -1.0]), "pole at z = 1"),
        ("DSMC", lambda d: d["model"].update(num=[0.0, 1.0, -2.0, 1.0]), "zero at z = 1"),
        ("DSMC", lambda d: d["model"].update(num=[1.0, 0.0, 0.0, 0.0]), "strictly proper"),
        ("DSMC", lambda d: d["observer"].update(gain=[0.1] * 4), "observer.gain has 4 entries; it needs 3"),
        ("DSMC", lambda d: d.update(info=3), "[info] must be a table"),
        ("DSMC", lambda d: d["feedforward"].update(preview=2.5), "preview must be an integer"),
    ],
)
def test_bad_spec_documents(which, change, fragment):
    with pytest.raises(EhatrackError) as err:
        _load(_mutated(which, change))
    msg = str(err.value)
    assert msg.startswith("s.toml: ") and fragment in msg, msg
    assert "\n" not in msg


def test_json_null_switches_a_stroke_guard_side_off():
    d = _mutated("DSMC", lambda d: d["limits"].update(y_min=None, y_max=250.0))
    spec = _load(d, "s.json")
    assert spec.limits.y_min is None and spec.limits.y_max == 250.0


# --- every design loads back to the same controller --------------------------------------------
@pytest.mark.parametrize("which", sorted(SPECS))
@pytest.mark.parametrize("ext", [".toml", ".json"])
def test_designs_round_trip_through_files(tmp_path, which, ext):
    spec = SPECS[which]
    back = load_spec(save_spec(spec, tmp_path / f"s{ext}"))
    assert _same(back, spec)


def test_designs_obey_the_dynamic_rules():
    for spec in SPECS.values():
        if spec.kind == "state":
            assert np.max(np.abs(state_loop_poles(spec))) < 1
            assert np.max(np.abs(observer_error_poles(spec))) < 1


def test_the_constructor_holds_the_same_rules():
    lqr = SPECS["LQR"]
    from dataclasses import replace

    with pytest.raises(EhatrackError, match="loop is unstable"):
        replace(lqr, k=np.array([5.0, 1.0, 1.0]))
    with pytest.raises(EhatrackError, match=r"limits\.u_max must be a number"):
        Limits(u_max=True)
    with pytest.raises(EhatrackError, match="outside the admissible range"):
        Limits(-1e300, 1e300)
    with pytest.raises(EhatrackError, match="PID loop is unstable"):
        ControllerSpec.pid(-30.0, model=lqr.model)


def test_bom_and_binary_spec_files(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + tomli_w.dumps(DOCS["PID"]).encode())
    assert load_spec(p).kind == "pid"
    b = tmp_path / "bin.json"
    b.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(EhatrackError, match="not a UTF-8 text file"):
        load_spec(b)
    with pytest.raises(EhatrackError, match="is a folder"):
        load_spec(tmp_path / "x.toml" if (tmp_path / "x.toml").mkdir() is None else None)
    j = tmp_path / "list.json"
    j.write_text("[1, 2]")
    with pytest.raises(EhatrackError, match="holds tables"):
        load_spec(j)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(EhatrackError):
        load_spec(deep)


def test_saving_checks_what_it_writes(tmp_path):
    with pytest.raises(EhatrackError, match=r"end in \.toml or \.json"):
        save_spec(SPECS["LQR"], tmp_path / "x.yaml")
    (tmp_path / "d.toml").mkdir()
    with pytest.raises(EhatrackError, match="is a folder"):
        save_spec(SPECS["LQR"], tmp_path / "d.toml")
    text = save_spec(SPECS["LQR"], tmp_path / "x.json").read_text()
    json.loads(text)  # strict JSON: NaN notes became null
    assert "NaN" not in text


# --- property-based: any document either loads or is refused with a message -------------------
_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=30),
    st.lists(st.one_of(st.integers(), st.text(max_size=3), st.booleans()), max_size=5),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _paths(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))


@st.composite
def _mutations(draw):
    which = draw(st.sampled_from(sorted(DOCS)))
    d = copy.deepcopy(DOCS[which])
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(d))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = d
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "delete", "rename", "add", "scale"]))
        if action == "replace":
            parent[path[-1]] = draw(_LEAF)
        elif action == "delete":
            del parent[path[-1]]
        elif action == "rename":
            parent[draw(st.text(min_size=1, max_size=10))] = parent.pop(path[-1])
        elif action == "add":
            parent[draw(st.text(min_size=1, max_size=10))] = draw(_LEAF)
        elif isinstance(parent[path[-1]], float) or (type(parent[path[-1]]) is int and abs(parent[path[-1]]) < 1e300):
            parent[path[-1]] = parent[path[-1]] * draw(st.sampled_from([-1.0, 0.0, 1e-6, 2.0, 1e6]))
        elif isinstance(parent[path[-1]], list) and parent[path[-1]]:
            lst = parent[path[-1]]
            i = draw(st.integers(0, len(lst) - 1))
            lst[i] = draw(st.floats(allow_nan=True, allow_infinity=True))
    return d


@settings(max_examples=_budget(2.5), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutations())
def test_mutated_specs_load_or_fail_with_a_message(d):
    try:
        spec = _load(d)
    except EhatrackError as exc:
        msg = str(exc)
        assert msg.startswith("s.toml: ") and len(msg) < 400 and "\n" not in msg, msg
        return
    # accepted: it must be a spec that obeys every rule and survives a file round trip
    back = _load(json.loads(json.dumps(spec.to_dict())))
    assert _same(back, spec)
    for key, value in spec.config_numbers().items():
        assert np.all(np.isfinite(value)) or key in ("y_min", "y_max"), key
    if spec.kind == "state":
        assert np.max(np.abs(state_loop_poles(spec))) < 1 and np.max(np.abs(observer_error_poles(spec))) < 1


_JSONISH = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=20,
)


@settings(max_examples=_budget(2), deadline=None)
@given(st.one_of(_JSONISH, st.dictionaries(st.sampled_from(SPEC_SCHEMA.table_names), _JSONISH, max_size=5)))
def test_arbitrary_documents_are_refused_with_a_message(doc):
    with pytest.raises(EhatrackError) as err:
        _load(doc)
    assert str(err.value).startswith("s.toml: ")


@settings(max_examples=_budget(0.6), deadline=None)
@given(
    st.floats(min_value=-2.0, max_value=2.0),
    st.floats(min_value=-2.0, max_value=2.0),
    st.floats(min_value=-2.0, max_value=2.0),
)
def test_random_gains_are_accepted_exactly_when_the_loop_is_stable(k1, k2, k3):
    d = _mutated("LQR", lambda d: (d["law"].update(k=[k1, k2, k3]), d["feedforward"].update(method="custom")))
    phi, gamma, _ = SPECS["LQR"].model.canonical()
    stable = np.max(np.abs(np.linalg.eigvals(phi - np.outer(gamma, [k1, k2, k3])))) < 1
    if stable:
        assert _load(d).k.tolist() == [k1, k2, k3]
    else:
        with pytest.raises(EhatrackError, match=r"law\.k: the loop is unstable"):
            _load(d)


def test_toml_file_with_every_table_written_by_hand(tmp_path):
    text = """
[controller]
name = "hand"
kind = "pid"
ts = 0.005

[pid]
kp = 1.8
ki = 0.03
kd = 0.16

[limits]
u_min = -5.0
u_max = 5.0
y_min = 0.0
y_max = 300.0

[info]
note = "tuned on the bench"
"""
    p = tmp_path / "hand.toml"
    p.write_text(text)
    spec = load_spec(p)
    assert spec.limits == Limits(-5.0, 5.0, 0.0, 0.0, 300.0, 0.0) and spec.model is None
    assert math.isclose(spec.kp, 1.8)
