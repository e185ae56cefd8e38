"""Experiment configs, twin parameters, model files and data files: strict schemas, plausibility, limits.

Each loader is also driven by Hypothesis: any document either loads or ends in
an :class:`EhatrackError` with a one-line message; nothing else may escape.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ehatrack.cli.schema import SCHEMAS, load
from ehatrack.design.api import DESIGN_TABLE, DesignParams
from ehatrack.errors import EhatrackError
from ehatrack.experiment.config import CONFIG_SCHEMA, config_from_dict, load_config
from ehatrack.ident.data import load_data
from ehatrack.ident.modelio import load_model, save_model
from ehatrack.model.discrete import paper_model
from ehatrack.twin.params import SCHEMA, default_params, load_params, params_from_dict

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = tomllib.loads((ROOT / "examples" / "experiment.toml").read_text())
TWIN = default_params().to_dict()


def _budget(share: float) -> int:
    """Examples for a test: ``share`` of the profile's budget (100 in `make test`, 1000 in CI)."""
    return max(5, int(settings.default.max_examples * share))


# --- experiment configs ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "doc,fragment",
    [
        ({"design": {"dsmc_c": 5, "dsmc_surface": "table"}}, "design.dsmc_c must be a list of numbers, got 5"),
        ({"design": {"lqr_r": "big"}}, 'design.lqr_r must be a number, got "big"'),
        ({"model": {"num": [0, [1, 2]], "den": [1, -0.5], "ts": 0.005}}, "flat list"),
        ({"model": {"num": [0.0, 1.0], "den": [1.0] + [0.0] * 2000, "ts": 0.005}}, "model order 1 to 8"),
        ({"model": {"num": [0.0, 1.0], "den": [1.0, -0.5], "ts": 10**400}}, "beyond the range of a double"),
        ({"trajectory": {"duration": 1e12}}, "trajectory.duration = 1e+12 s is outside"),
        ({"metrics": {"rmse_window": [0.0, 300.0]}}, "ends after the run (200 s)"),
        ({"metrics": {"rmse_window": [10.0, 5.0]}}, "t0 < t1"),
        ({"design": {"switching": "sign", "boundary": 2.0}}, "boundary has no effect with switching = 'sign'"),
        ({"design": {"exponent": 0.3}}, "exponent has no effect"),
        ({"design": {"dsmc_c": [1, 2, 3]}}, "dsmc_c has no effect with dsmc_surface = 'lqr'"),
        ({"design": {"dsmc_surface": "table", "dsmc_c": [1.0, -1.0082]}}, "the order-3 model needs 3"),
        ({"design": {"zero_radius": 20.0}}, "feedforward filter would be unstable"),
        ({"design": {"pid": "classic", "pid_kp": 1.0}}, "chooses the gains itself"),
        ({"design": {"lqr_q": [[1, 0], [0, 1, 2]]}}, "must be square"),
        ({"plant": {"deadband": 0.2}}, "deadband has no effect on the twin"),
        ({"plant": {"kind": "linear", "twin_params": "x.toml"}}, "twin_params has no effect on a linear plant"),
        ({"plant": {"overrides": {"massa": 3}}}, "did you mean mass_kg"),
        ({"plant": {"overrides": {"supply_bar": 1e9}}}, "outside the plausible range"),
        ({"plant": {"overrides": {"stroke_mm": 90.0}}}, "outside the stroke [0, 90] mm (the twin's stroke_mm)"),
        (
            {"plant": {"kind": "linear"}, "limits": {"y_min": 0.0, "y_max": 50.0}},
            "outside the stroke [0, 50] mm (the stroke guard",
        ),
        ({"plant": {"kind": "linear"}, "trajectory": {"points": [320.0]}}, "the paper's bench"),
        ({"plant": {"seed": -1}}, "plant.seed = -1 is outside"),
        ({"plant": {"kind": "Twin"}}, 'did you mean "twin"'),
        ({"controllers": {"A": 3}}, "must be a spec file name"),
        ({"controllers": {"A\nB": "x.toml"}}, "control character"),
        ({"model": {"file": "m.toml", "num": [1.0]}}, "num has no effect with file"),
        ({"model": {"num": [0.0, 1.0], "den": [1.0, -0.5]}}, "missing key model.ts"),
        ({"trajectroy": {}}, "did you mean [trajectory]"),
        ({"trajectory": {"duraton": 20.0}}, "did you mean trajectory.duration"),
        ({"trajectory": {"points": [10.0] * 20000}}, "1 to 10000 entries"),
        (
            {"trajectory": {"points": [10.0], "duration": 86400.0}},
            "samples; at most 1e+07 (13.9 h at this sample time)",
        ),
        ({"limits": {"u_max": 12.0}}, "limits.u_max = 12 V is outside"),
        ({"model": 5}, "[model] must be a table"),
    ],
)
def test_bad_configs(tmp_path, doc, fragment):
    with pytest.raises(EhatrackError) as err:
        config_from_dict(doc, tmp_path, "c.toml")
    assert fragment in str(err.value) and str(err.value).startswith("c.toml"), str(err.value)


def test_the_example_config_and_its_defaults_agree_with_the_library(tmp_path):
    cfg = config_from_dict(EXAMPLE, tmp_path, "example.toml")
    assert cfg.plant.kind == "linear" and cfg.params.switching == "boundary"
    defaults = DesignParams()
    for f in DESIGN_TABLE.fields:  # the documented default is the one the code uses
        assert f.default in (None, getattr(defaults, f.name)) or tuple(f.default) == getattr(defaults, f.name), f.name


def test_trajectory_csv_with_bom_and_junk(tmp_path):
    (tmp_path / "ref.csv").write_text("\ufefft,r\n0,10\n0.005,11\n", encoding="utf-8")
    cfg = config_from_dict({"plant": {"kind": "linear"}, "trajectory": {"csv": "ref.csv"}}, tmp_path, "c.toml")
    assert cfg.trajectory.r.tolist() == [10.0, 11.0]
    (tmp_path / "bin.csv").write_bytes(b"\x89PNG\x00\x01")
    (tmp_path / "toml.csv").write_text("[model]\nb = [1]\n")
    for name, fragment in (("bin.csv", "not UTF-8 text"), ("toml.csv", "names neither")):
        with pytest.raises(EhatrackError, match=fragment) as err:
            config_from_dict({"plant": {"kind": "linear"}, "trajectory": {"csv": name}}, tmp_path, "c.toml")
        assert "[model]" not in str(err.value)  # the file's content is not echoed


def test_config_file_errors(tmp_path):
    p = tmp_path / "c.toml"
    p.write_bytes(b"\xef\xbb\xbf[plant]\nkind = 'linear'\n")
    assert load_config(p).plant.kind == "linear"
    with pytest.raises(EhatrackError, match="are TOML files"):
        load_config(tmp_path / "c.json")
    (tmp_path / "d.toml").mkdir()
    with pytest.raises(EhatrackError, match="is a folder"):
        load_config(tmp_path / "d.toml")


_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=10),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=12),
    st.lists(st.one_of(st.integers(-5, 5), st.text(max_size=3), st.lists(st.integers(), max_size=2)), max_size=4),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


def _leaves(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _leaves(v, (*prefix, k))


def _mutate(draw, doc, extra_keys=()):
    d = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_leaves(d))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = d
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "delete", "rename", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(_LEAF)
        elif action == "delete":
            del parent[path[-1]]
        elif action == "rename":
            parent[draw(st.one_of(st.text(min_size=1, max_size=8), st.sampled_from(extra_keys or ["x"])))] = parent.pop(
                path[-1]
            )
        else:
            parent[draw(st.one_of(st.text(min_size=1, max_size=8), st.sampled_from(extra_keys or ["x"])))] = draw(_LEAF)
    return d


_SHORT = {"trajectory": {"points": [40.0, 60.0], "duration": 10.0, "transition": 1.0}, "plant": {"kind": "linear"}}
_CONFIG_KEYS = sorted({f.name for t in CONFIG_SCHEMA.tables for f in t.fields} | set(CONFIG_SCHEMA.table_names))


@settings(max_examples=_budget(1.5), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mutated_configs_load_or_fail_with_a_message(tmp_path_factory, data):
    base = {**copy.deepcopy(EXAMPLE), **_SHORT}
    base.pop("metrics")
    doc = _mutate(data.draw, base, _CONFIG_KEYS)
    try:
        cfg = config_from_dict(doc, tmp_path_factory.mktemp("c"), "c.toml")
    except EhatrackError as exc:
        assert str(exc).startswith("c.toml") and "\n" not in str(exc) and len(str(exc)) < 500, str(exc)
        return
    assert cfg.trajectory.r.size <= 10_000_000 and np.all(np.isfinite(cfg.trajectory.r))


# --- twin parameters -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "key,value,fragment",
    [
        ("supply_bar", 1e9, "supply_bar = 1e+09 bar is outside the plausible range 2 <= x <= 700 bar"),
        ("mass_kg", 1e-9, "mass_kg = 1e-09 kg is outside the plausible range"),
        ("dead_volume_a_cm3", 1e-9, "dead_volume_a_cm3 = 1e-09 cm^3 is outside the plausible range"),
        ("dead_volume_a_cm3", 0.5, "dead_volume_a_cm3 is below 0.1 % of the swept volume"),
        ("dead_volume_b_cm3", 2e5, "dead_volume_b_cm3 = 200000 cm^3 is outside the plausible range"),
        ("stroke_mm", 1e-6, "stroke_mm = 1e-06 mm is outside the plausible range"),
        ("bulk_modulus_mpa", 1e5, "mineral oil"),
        ("force_n", 3e4, "the piston could not move"),
        ("coulomb_n", 2.5e2, None),
        ("rated_flow_l_min", 1e6, "rated_flow_l_min"),
        ("natural_frequency_rad_s", 1e7, "spool bandwidths"),
        ("seed", 2**70, "seed must fit in 64 bits"),
        ("mass_kg", 10**400, "beyond the range of a double"),
        ("mass_kg", True, "must be a number"),
    ],
)
def test_implausible_twin_parameters_say_why(key, value, fragment):
    if fragment is None:
        assert default_params().replace(**{key: value, "static_n": 300.0}).coulomb_n == value
        return
    with pytest.raises(EhatrackError) as err:
        default_params().replace(**{key: value})
    assert fragment in str(err.value), str(err.value)


def test_twin_file_typos_name_the_nearest_key(tmp_path):
    d = copy.deepcopy(TWIN)
    d["valve"]["dampign"] = d["valve"].pop("damping")
    with pytest.raises(EhatrackError, match=r"unknown key \[valve\] dampign \(did you mean damping\?\)"):
        params_from_dict(d, "p.toml")
    d = copy.deepcopy(TWIN)
    d["cylindre"] = d.pop("cylinder")
    with pytest.raises(EhatrackError, match=r"unknown table \[cylindre\] \(did you mean \[cylinder\]\?\)"):
        params_from_dict(d, "p.toml")
    p = tmp_path / "p.toml"
    p.write_bytes(b"\xef\xbb\xbf" + tomli_w.dumps(TWIN).encode())
    assert load_params(p) == default_params()
    p.write_bytes(b"\x00\xff\xfe junk")
    with pytest.raises(EhatrackError, match="not a UTF-8 text file"):
        load_params(p)


def test_a_twin_value_of_the_wrong_type_is_shown_short():
    # found by the Hypothesis test below: a table holding a 400-digit integer was echoed whole
    d = copy.deepcopy(TWIN)
    d["timing"]["substeps"] = {"x": 10**400, "y": 3}
    with pytest.raises(EhatrackError, match=r"\[timing\] substeps must be a number, got \{") as err:
        params_from_dict(d, "p.toml")
    assert len(str(err.value)) < 120, str(err.value)


@settings(max_examples=_budget(1.5), deadline=None)
@given(st.data())
def test_mutated_twin_files_load_or_fail_with_a_message(data):
    doc = _mutate(data.draw, TWIN, sorted(SCHEMA))
    try:
        p = params_from_dict(doc, "p.toml")
    except EhatrackError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 500, str(exc)
        return
    assert p.to_dict() == params_from_dict(p.to_dict()).to_dict()


@settings(max_examples=_budget(1), deadline=None)
@given(st.sampled_from(sorted(SCHEMA)), st.floats(allow_nan=True, allow_infinity=True))
def test_every_accepted_twin_value_lies_in_its_declared_range(key, value):
    try:
        p = default_params().replace(
            **{key: int(value) if SCHEMA[key].kind == "int" and value == value // 1 else value}
        )
    except (EhatrackError, OverflowError, ValueError):
        return
    lo, hi = SCHEMA[key].lo, SCHEMA[key].hi
    assert lo <= getattr(p, key) <= hi


# --- model files ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "doc,fragment",
    [
        ({"model": {"b": [0.5], "a": [1, -0.9], "nk": 10**10, "ts": 0.1}}, "at most 1000"),
        ({"model": {"b": [0.5] * 500, "a": [1, -0.9], "nk": 1, "ts": 0.1}}, "at most 100"),
        ({"model": {"b": [0.5], "a": [1, -0.9], "nk": 1, "ts": 10**400}}, "positive number of seconds"),
        ({"model": {"b": [0.5], "a": [1, -0.9], "nk": 1, "ts": 0.1, "kn": 2}}, "did you mean nk"),
        ({"model": {"b": [0.5], "a": [1, -0.9], "nk": 1, "ts": 0.1}, "identifcation": {}}, "did you mean"),
        ({"model": {"b": [0.5], "a": [1, -0.9], "nk": True, "ts": 0.1}}, "nk must be an integer"),
        ({"model": {"b": 0.5, "a": [1, -0.9], "nk": 1, "ts": 0.1}}, "list of numbers"),
        (
            {"model": {"b": [0.5], "a": [1, -0.9], "nk": 1, "ts": 0.1}, "version": 2},
            "version 2, written by a newer ehatrack",
        ),
        ({"model": {"b": [0.5], "a": [1, -0.9], "nk": 1, "ts": 0.1, "name": "a\nb"}}, "printable"),
        ({"format": "something.else", "model": {}}, "is no file kind ehatrack knows"),
    ],
)
def test_bad_model_files(tmp_path, doc, fragment):
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(EhatrackError) as err:
        load_model(p)
    assert fragment in str(err.value), str(err.value)


def test_model_file_with_bom_and_the_runtime_order_limit(tmp_path):
    p = save_model(paper_model(), tmp_path / "m.toml")
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    assert load_model(p).order == 3
    from ehatrack.spec.vocabulary import MAX_ORDER

    q = tmp_path / "big.json"
    q.write_text(json.dumps({"model": {"b": [0.5], "a": [1.0] + [0.0] * 11 + [0.1], "nk": 1, "ts": 0.005}}))
    assert load_model(q).order == 12  # a model file may hold it ...
    with pytest.raises(EhatrackError, match="the runtime takes at most 8"):
        load_model(q, MAX_ORDER)  # ... but nothing is designed on it


@settings(max_examples=_budget(1.5), deadline=None)
@given(st.data())
def test_mutated_model_files_load_or_fail_with_a_message(tmp_path_factory, data):
    base = json.loads(
        json.dumps(
            {
                "format": "ehatrack.model",
                "version": 1,
                "model": {
                    "b": [-0.03093, 0.3836, -0.2738],
                    "a": [1.0, -1.887, 1.056, -0.1695],
                    "nk": 1,
                    "ts": 0.005,
                    "name": "m",
                },
            }
        )
    )
    doc = _mutate(data.draw, base, ["b", "a", "nk", "ts", "name", "model", "format", "identification"])
    p = tmp_path_factory.mktemp("m") / "m.json"
    p.write_text(json.dumps(doc))
    try:
        m = load_model(p)
    except EhatrackError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 500, str(exc)
        return
    assert np.all(np.isfinite(m.den)) and m.order <= 1100


# --- data files ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "content,fragment",
    [
        (b"", "the file is empty"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\xff", "not a CSV data file"),
        (b"[model]\nb = [1]\n", "does not look like a CSV data file"),
        (b"t;u;y\n0;1;2\n", "separated by ';'"),
        (b"t,u,y\n", "no data rows"),
        (b"t,u,y\n0,1e300,2\n0.005,1,2\n0.01,1,3\n", "rescale the signal"),
        (b"t,u,y\n0,1,2\n0.005,x" + b"y" * 100 + b",2\n", "'xyyyyyyyyyyyyyyyyyyyy...' is not a number"),
    ],
)
def test_bad_csv_data(tmp_path, content, fragment):
    p = tmp_path / "d.csv"
    p.write_bytes(content)
    with pytest.raises(EhatrackError) as err:
        load_data(p)
    assert fragment in str(err.value), str(err.value)


def test_bom_csv_and_bad_mat_files(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbft,u,y\n0,1,2\n0.005,1,2\n0.01,1,3\n")
    assert load_data(p).n == 3
    import scipy.io

    for name, content, fragment in (
        ("empty.mat", b"", "the file is empty"),
        ("junk.mat", b"garbage that is not MATLAB", "not a readable MATLAB .mat file"),
    ):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(EhatrackError, match=fragment):
            load_data(tmp_path / name)
    scipy.io.savemat(tmp_path / "m.mat", {"x": np.zeros((3, 3))})
    with pytest.raises(EhatrackError, match=r"no signal vectors .* it holds x \(3x3"):
        load_data(tmp_path / "m.mat")


@settings(max_examples=_budget(1.5), deadline=None)
@given(
    st.lists(
        st.lists(st.one_of(st.floats(allow_nan=True), st.text(max_size=6), st.integers()), min_size=0, max_size=4),
        max_size=8,
    ),
    st.sampled_from(["t,u,y", "u,y", "t,u", "", "t,u,y,r", "\ufefft,u,y"]),
)
def test_random_csv_data_loads_or_fails_with_a_message(tmp_path_factory, rows, header):
    text = header + "\n" + "\n".join(",".join(str(c) for c in row) for row in rows) + "\n"
    p = tmp_path_factory.mktemp("d") / "d.csv"
    p.write_text(text, encoding="utf-8")
    try:
        d = load_data(p, ts=0.005)
    except EhatrackError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 500, str(exc)
        return
    assert d.n >= 1 and np.all(np.isfinite(d.u))


# --- the documented formats ------------------------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(SCHEMAS))
def test_every_file_kind_documents_every_key(kind):
    schema = load(kind)
    text = schema.markdown()
    js = schema.json_schema()
    for t in schema.tables:
        assert (f"[{t.name}]" if t.entries is None else f"[{t.name}.NAME]") in text and t.name in js["properties"]
        tables = [t]
        while tables:  # the table, its tables of entries and its sub-tables
            t = tables.pop()
            tables += [t.entries] if t.entries is not None else []
            tables += [f.sub for f in t.fields if f.sub is not None]
            for f in t.fields:
                assert f"`{f.name}`" in text
                assert f.unit or f.kind in ("choice", "bool", "str", "strs", "table"), (kind, t.name, f.name)
                if f.kind in ("float", "int", "floats"):
                    assert f.range_text(), (kind, t.name, f.name)


def test_the_formats_page_is_the_declarations():
    from ehatrack.cli.schema import page

    text = (ROOT / "docs" / "file-formats.md").read_text()
    assert text == page(), "docs/file-formats.md is stale: run `python -m ehatrack.cli.schema docs/file-formats.md`"


def test_a_quoted_cell_with_a_line_break_is_shown_on_one_line(tmp_path):
    # found by the Hypothesis test above: a quoted CSV cell spanning two lines
    p = tmp_path / "d.csv"
    p.write_text('u,y\n"0\n1",0\n0,1\n', encoding="utf-8")
    with pytest.raises(EhatrackError, match=r"'0\\n1' is not a number") as exc:
        load_data(p, ts=0.005)
    assert "\n" not in str(exc.value)


# --- campaign files --------------------------------------------------------------------------------
from ehatrack.campaign import campaign_from_dict, load_campaign  # noqa: E402
from ehatrack.campaign.schema import CAMPAIGN_SCHEMA, COST_NAMES, MAX_RUNS  # noqa: E402
from ehatrack.campaign.tune import COSTS, tune_settings  # noqa: E402

_SMALL_CAMPAIGN = {
    "campaign": {"name": "t", "seed": 5, "draws": 2, "combine": "factorial", "batch": 0},
    "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
    "trajectories": {"a": {"points": [60.0, 90.0], "start": 60.0, "duration": 4.0, "transition": 1.0}},
    "controllers": {
        "DSMC": {"design": "dsmc", "switching": "boundary", "boundary": 2.0, "grid": {"dsmc_rho": [100.0, 200.0]}},
        "LQR+DOB": {"design": "lqr", "disturbance_noise": 0.01},
    },
    "grid": {"supply_bar": {"values": [60.0, 100.0], "unit": "bar"}},
    "random": {
        "mass": {"params": ["mass_kg"], "dist": "uniform", "low": 0.8, "high": 1.4, "relative": True},
        "bulk": {"params": ["bulk_modulus_mpa"], "dist": "lognormal", "median": 1000.0, "sigma": 0.2},
        "delay": {"params": ["delay_s"], "dist": "choice", "values": [0.0, 0.001]},
    },
    "metrics": {"names": ["rmse", "control_tv"], "rmse_window": [0.0, 4.0]},
    "tune": {
        "controller": "LQR+DOB",
        "trials": 3,
        "cost": "max",
        "tv_weight": 0.001,
        "params": {"lqr_r": {"low": 1.0, "high": 100.0, "log": True}, "observer": {"choices": ["kalman"]}},
    },
}


def _names(t) -> set:
    out = {f.name for f in t.fields} | ({t.name} if t.name else set())
    if t.entries is not None:
        out |= _names(t.entries)
    for f in t.fields:
        if f.sub is not None:
            out |= _names(f.sub)
    return out


_CAMPAIGN_KEYS = sorted(set().union(*(_names(t) for t in CAMPAIGN_SCHEMA.tables)) - {""})


def test_the_example_campaign_and_the_small_one_load(tmp_path):
    c = load_campaign(ROOT / "examples" / "campaign.toml")
    assert c.name == "example" and len(c.controllers) == 4 and c.draws == 3
    small = campaign_from_dict(_SMALL_CAMPAIGN, tmp_path, "c.toml")
    assert [e.name for e in small.controllers] == ["DSMC[dsmc_rho=100]", "DSMC[dsmc_rho=200]", "LQR+DOB"]
    assert tune_settings(_SMALL_CAMPAIGN["tune"], small, "c.toml").params[1].choices == ("kalman",)
    assert set(COSTS) == set(COST_NAMES)  # the schema's words are the tuner's


def test_a_campaign_file_of_another_kind_or_broken_says_so(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = 1.0\n')
    twin = tmp_path / "p.toml"
    twin.write_text(tomli_w.dumps(TWIN))
    for path, fragment in (
        (spec, "s.toml: this is a controller spec, not a campaign file"),
        (twin, "p.toml: this is a twin parameter file, not a campaign file"),
        (tmp_path / "c.json", "campaign files are TOML files"),
        (tmp_path / "missing.toml", "no such campaign file"),
    ):
        with pytest.raises(EhatrackError, match=re.escape(fragment)):
            load_campaign(path)
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + tomli_w.dumps({"campaign": {"name": "b"}, "plant": {"kind": "linear"}}).encode())
    assert load_campaign(p).name == "b"


@settings(max_examples=_budget(1.5), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mutated_campaign_files_load_or_fail_with_a_message(tmp_path_factory, data):
    doc = _mutate(data.draw, _SMALL_CAMPAIGN, _CAMPAIGN_KEYS)
    try:
        c = campaign_from_dict(doc, tmp_path_factory.mktemp("c"), "c.toml")
        if "tune" in doc:
            tune_settings(doc["tune"], c, "c.toml")
    except EhatrackError as exc:
        assert str(exc).startswith("c.toml") and "\n" not in str(exc) and len(str(exc)) < 500, str(exc)
        return
    n_points = 1
    for f in c.grid:
        n_points *= len(f.values)
    assert len(c.controllers) * len(c.trajectories) * n_points * c.draws <= MAX_RUNS
    assert all(math.isfinite(v) for f in c.grid for v in f.values)
