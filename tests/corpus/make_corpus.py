"""Write tests/corpus: the bad inputs found while working on the input checks, one file each, and expected.toml.

Run from the repository root: `.venv/bin/python tests/corpus/make_corpus.py tests/corpus`.
"""

import copy
import json
import sys
from pathlib import Path

import tomli_w

from ehatrack.design.api import DesignParams, design, design_all
from ehatrack.twin.params import default_params

C = Path(sys.argv[1])
specs = {
    **design_all(),
    "BL": design(None, "dsmc", DesignParams(switching="boundary", boundary=2.0), "BL"),
    "DOB": design(None, "dsmc", DesignParams(disturbance_noise=0.01), "DOB"),
}
expected = {"spec": {}, "config": {}, "twin": {}, "model": {}, "data": {}, "campaign": {}, "rig": {}}


def spec(name, which, change, fragment, ext="toml"):
    d = specs[which].to_dict()
    d.pop("info", None)
    change(d)
    p = C / "spec" / f"{name}.{ext}"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(tomli_w.dumps(d) if ext == "toml" else json.dumps(d, indent=1))
    expected["spec"][p.name] = fragment


def raw(kind, name, data, fragment):
    p = C / kind / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    expected[kind][p.name] = fragment


spec("swiching", "DSMC", lambda d: d["law"].update(swiching=d["law"].pop("switching")), "did you mean law.switching?")
spec("feedforwrd", "DSMC", lambda d: d.update(feedforwrd=d.pop("feedforward")), "did you mean [feedforward]?")
spec("cc-for-c", "DSMC", lambda d: d["law"].update(cc=d["law"].pop("c")), "did you mean law.c?")
spec("u_max-true", "DSMC", lambda d: d["limits"].update(u_max=True), "limits.u_max must be a number (V), got true")
spec("u_max-string", "DSMC", lambda d: d["limits"].update(u_max="10"), "write it without quotes")
spec("controller-number", "PID", lambda d: d.update(controller=5), "[controller] must be a table", "json")
spec("ts-huge-int", "PID", lambda d: d["controller"].update(ts=10**400), "beyond the range of a double", "json")
spec("unstable-feedforward", "DSMC", lambda d: d["feedforward"].update(a=[1.0, -2.0]), "feedforward filter is unstable")
spec("destabilising-K", "LQR", lambda d: d["law"].update(k=[5.0, 1.0, 1.0]), "loop is unstable on the spec's own model")
spec("unstable-observer", "LQR", lambda d: d["observer"].update(gain=[0.0, 0.0, 0.0]), "observer error dynamics")
spec("unstable-model", "LQR", lambda d: d["model"].update(den=[1.0, -3.0, 1.0, 0.2]), "law.k: the loop is unstable")
spec("thin-boundary", "BL", lambda d: d["law"].update(boundary=0.01), "is too thin")
spec("boundary-with-sign", "DSMC", lambda d: d["law"].update(boundary=2.0), "no effect with switching = 'sign'")
spec("law-in-pid", "PID", lambda d: d.update(law={"k": [1.0]}), "not used by a controller of kind = 'pid'")
spec("preview-17", "DSMC", lambda d: d["feedforward"].update(preview=17), "EHA_MAX_PREVIEW")
spec("preview-huge-int", "DSMC", lambda d: d["feedforward"].update(preview=10**350), "preview", "json")
spec("ragged-num", "DSMC", lambda d: d["model"].update(num=[0.0, [1.0, 2.0], 3.0]), "flat list", "json")
spec("order-12", "DSMC", lambda d: d["model"].update(den=[1.0] + [0.0] * 12), "model order 1 to 8")
spec("newline-key", "DSMC", lambda d: d["controller"].update({"\n": "x"}), 'unknown key controller."\\n"', "json")
spec("newline-table", "DSMC", lambda d: d.update({"\n": {}}), 'unknown table ["\\n"]', "json")
spec("u-limits-reversed", "DSMC", lambda d: d["limits"].update(u_min=5.0, u_max=1.0), "u_min (5 V) must be below u_max")
spec("u_fault-outside", "PID", lambda d: d["limits"].update(u_fault=20.0), "limits.u_fault = 20 V is outside")
spec("pid-unstable", "PID", lambda d: d["pid"].update(kp=50.0), "PID loop is unstable")
spec("pole-at-one", "PID", lambda d: d.update(feedforward={"b": [1.0], "a": [1.0, -1.0]}), "pole at z = 1")
raw("spec", "binary.json", b"\x89PNG\r\n\x1a\n\x00\x00", "not a UTF-8 text file")
raw("spec", "not-toml.toml", "[controller\nkind=", "not valid TOML")
raw("spec", "json-list.json", "[1, 2]", "holds tables")
raw(
    "spec",
    "bom.toml",
    b"\xef\xbb\xbf[controller]\nkind = 'pid'\nts = 0.005\n[pid]\nkp = 1.8\nkpp = 1\n",
    "did you mean pid.kp?",
)

ex = {"plant": {"kind": "linear"}, "trajectory": {"points": [40.0, 60.0], "duration": 8.0, "transition": 1.0}}


def cfg(name, extra, fragment):
    d = copy.deepcopy(ex)
    for k, v in extra.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    raw("config", f"{name}.toml", tomli_w.dumps(d), fragment)


cfg("dsmc_c-number", {"design": {"dsmc_c": 5, "dsmc_surface": "table"}}, "design.dsmc_c must be a list of numbers")
cfg("lqr_r-string", {"design": {"lqr_r": "big"}}, 'design.lqr_r must be a number, got "big"')
cfg("order-2000", {"model": {"num": [0.0, 1.0], "den": [1.0] + [0.0] * 2000, "ts": 0.005}}, "model order 1 to 8")
cfg(
    "duration-petabytes",
    {"trajectory": {"points": [40.0], "duration": 1e12}},
    "trajectory.duration = 1e+12 s is outside",
)
cfg("duration-samples", {"trajectory": {"points": [40.0], "duration": 80000.0}}, "at most 1e+07")
cfg("rmse-after-end", {"metrics": {"rmse_window": [0.0, 300.0]}}, "ends after the run (8 s)")
cfg("boundary-with-sign", {"design": {"switching": "sign", "boundary": 2.0}}, "boundary has no effect")
cfg("deadband-on-twin", {"plant": {"kind": "twin", "deadband": 0.1}}, "deadband has no effect on the twin")
cfg("twin-supply-1e9", {"plant": {"kind": "twin", "overrides": {"supply_bar": 1e9}}}, "outside the plausible range")
cfg("beyond-twin-stroke", {"plant": {"kind": "twin", "overrides": {"stroke_mm": 50.0}}}, "(the twin's stroke_mm)")
cfg("beyond-guard", {"limits": {"y_min": 0.0, "y_max": 50.0}}, "outside the stroke [0, 50] mm (the stroke guard")
cfg("zero-radius-20", {"design": {"zero_radius": 20.0}}, "feedforward filter would be unstable")
cfg("trajectroy", {"trajectroy": {}}, "did you mean [trajectory]?")
cfg("seed-negative", {"plant": {"seed": -1}}, "plant.seed = -1 is outside")

twin = default_params().to_dict()


def tw(name, section, key, value, fragment):
    d = copy.deepcopy(twin)
    d[section][key] = value
    raw("twin", f"{name}.toml", tomli_w.dumps(d), fragment)


tw("supply-1e9", "supply", "supply_bar", 1e9, "industrial hydraulics runs at up to about 700 bar")
tw("mass-1e-9", "load", "mass_kg", 1e-9, "mass_kg = 1e-09 kg is outside the plausible range")
tw(
    "dead-volume-1e-9",
    "cylinder",
    "dead_volume_a_cm3",
    1e-9,
    "dead_volume_a_cm3 = 1e-09 cm^3 is outside the plausible range",
)
tw("stroke-1e-6", "cylinder", "stroke_mm", 1e-6, "stroke_mm = 1e-06 mm is outside the plausible range")
tw("bore-1e300", "cylinder", "bore_mm", 1e300, "bore_mm = 1e+300 mm is outside the plausible range")
tw("substeps-nan", "timing", "substeps", float("nan"), "substeps must be an integer")
tw("seed-inf", "sensor", "seed", float("inf"), "seed must be an integer")
tw("load-too-big", "load", "force_n", 3e4, "the piston could not move")
d = copy.deepcopy(twin)
d["valve"]["dampign"] = d["valve"].pop("damping")
raw("twin", "dampign.toml", tomli_w.dumps(d), "did you mean damping?")

m = {
    "format": "ehatrack.model",
    "version": 1,
    "model": {"b": [-0.03093, 0.3836, -0.2738], "a": [1.0, -1.887, 1.056, -0.1695], "nk": 1, "ts": 0.005},
}


def mo(name, change, fragment):
    d = copy.deepcopy(m)
    change(d["model"])
    raw("model", f"{name}.json", json.dumps(d), fragment)


mo("delay-1e10", lambda x: x.update(nk=10**10), "at most 1000")
mo("delay-huge-int", lambda x: x.update(nk=10**400), "at most 1000")
mo("kn-for-nk", lambda x: x.update(kn=x.pop("nk")), "did you mean nk?")
mo("b-500", lambda x: x.update(b=[0.1] * 500), "at most 100")
mo("ts-huge-int", lambda x: x.update(ts=10**400), "positive number of seconds")

raw("data", "empty.mat", b"", "the file is empty")
raw("data", "junk.mat", b"not a mat file", "not a readable MATLAB .mat file")
raw("data", "bom.csv", b"\xef\xbb\xbft,u,y\n0,1,2\n0.005,1,2\n0.01,1,\n", "line 4, column 'y' is empty")
raw("data", "binary.csv", b"\x89PNG\r\n\x1a\n\x00\xff", "not a CSV data file")
raw("data", "toml-as-csv.csv", "[model]\nb = [1]\n", "does not look like a CSV data file")
raw("data", "semicolons.csv", "t;u;y\n0;1;2\n0.005;1;2\n", "separated by ';'")
raw("data", "near-1e300.csv", "t,u,y\n0,1e300,2\n0.005,1,2\n0.01,1,3\n", "rescale the signal")

ca = {
    "campaign": {"name": "corpus", "seed": 3, "draws": 2},
    "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
    "controllers": {"DSMC": {"design": "dsmc"}, "LQR": {"design": "lqr"}},
    "grid": {"supply_bar": {"values": [60.0, 100.0], "unit": "bar"}},
    "random": {"mass": {"params": ["mass_kg"], "dist": "uniform", "low": 0.8, "high": 1.4, "relative": True}},
    "metrics": {"names": ["rmse", "control_tv"]},
    "tune": {"controller": "DSMC", "trials": 3, "params": {"dsmc_rho": {"low": 20.0, "high": 400.0, "log": True}}},
}


def camp(name, change, fragment):
    d = copy.deepcopy(ca)
    change(d)
    raw("campaign", f"{name}.toml", tomli_w.dumps(d), fragment)


camp("sede", lambda d: d["campaign"].update(sede=1), "unknown key campaign.sede (did you mean campaign.seed?)")
camp("grdi", lambda d: d.update(grdi=d.pop("grid")), "unknown table [grdi] (did you mean [grid]?)")
camp("draws-zero", lambda d: d["campaign"].update(draws=0), "campaign.draws = 0 is outside the admissible range")
camp("draws-missing", lambda d: d["campaign"].pop("draws"), "missing key campaign.draws")
camp(
    "runs-too-many",
    lambda d: (d["campaign"].update(draws=10**6), d["grid"]["supply_bar"].update(values=[60.0, 80.0, 100.0])),
    "the campaign has 6,000,000 runs; one campaign takes at most 5,000,000",
)
camp("values-string", lambda d: d["grid"]["supply_bar"].update(values=[60.0, "80"]), "write it without quotes")
camp("valeus", lambda d: d["grid"]["supply_bar"].update(valeus=d["grid"]["supply_bar"].pop("values")), "valeus")
camp("supply-no-param", lambda d: d["grid"].update(supply=d["grid"].pop("supply_bar")), "did you mean supply_bar?")
camp("dist-gauss", lambda d: d["random"]["mass"].update(dist="gauss"), 'random.mass.dist must be one of "uniform"')
camp("low-above-high", lambda d: d["random"]["mass"].update(low=2.0), "random.mass: uniform needs low < high")
camp("std-with-uniform", lambda d: d["random"]["mass"].update(std=0.1), "random.mass.std has no effect with dist")
camp("normal-without-std", lambda d: d["random"]["mass"].update(dist="normal", mean=1.0), "random.mass.low has no")
camp("params-massa", lambda d: d["random"]["mass"].update(params=["massa"]), "(did you mean mass_kg?)")
camp("relative-yes", lambda d: d["random"]["mass"].update(relative="yes"), "random.mass.relative must be true or false")
camp(
    "two-factors",
    lambda d: d["random"].update(m2={"params": ["supply_bar"], "dist": "choice", "values": [70.0]}),
    "also set by grid.supply_bar",
)
camp(
    "design-mpc", lambda d: d["controllers"]["LQR"].update(design="mpc"), 'controllers.LQR.design must be one of "dsmc"'
)
camp("rho-in-controller", lambda d: d["controllers"]["DSMC"].update(rho=3.0), "unknown key controllers.DSMC.rho")
camp(
    "lqr_r-string",
    lambda d: d["controllers"]["LQR"].update(lqr_r="big"),
    'controllers.LQR.lqr_r must be a number, got "big"',
)
camp(
    "sweep-not-list",
    lambda d: d["controllers"]["DSMC"].update(grid={"dsmc_rho": 3.0}),
    "controllers.DSMC.grid.dsmc_rho must be a list",
)
camp(
    "sweep-typo",
    lambda d: d["controllers"]["DSMC"].update(grid={"dsmc_roh": [3.0]}),
    "did you mean controllers.DSMC.grid.dsmc_rho?",
)
camp(
    "spec-and-design",
    lambda d: d["controllers"].update(X={"spec": "x.toml", "design": "lqr"}),
    "controllers.X.design has no effect with spec",
)
camp("controller-number", lambda d: d["controllers"].update(X=3), "controllers.X must be a string, got 3")
camp("metric-itae", lambda d: d["metrics"].update(names=["rmse", "itae"]), 'metrics.names[1] must be one of "rmse"')
camp("metric-twice", lambda d: d["metrics"].update(names=["rmse", "rmse"]), "metrics.names lists rmse twice")
camp(
    "trajectory-duraton",
    lambda d: d.update(trajectories={"a": {"duraton": 4.0}}),
    "did you mean trajectories.a.duration?",
)
camp("tune-tirals", lambda d: d["tune"].update(tirals=3), "unknown key tune.tirals (did you mean tune.trials?)")
camp("tune-seed-2-40", lambda d: d["tune"].update(seed=2**40), "Optuna's sampler takes 32-bit seeds")
camp(
    "tune-range-hgih",
    lambda d: d["tune"]["params"]["dsmc_rho"].update(hgih=4.0),
    "did you mean tune.params.dsmc_rho.high?",
)
camp("tune-cost-worst", lambda d: d["tune"].update(cost="worst"), 'tune.cost must be one of "max", "p95", "mean"')
raw("campaign", "not-toml.toml", "[campaign\nname = 1", "not valid TOML")
raw(
    "campaign",
    "spec-as-campaign.toml",
    "[controller]\nkind = 'pid'\nts = 0.005\n[pid]\nkp = 1.0\n",
    "this is a controller spec, not a campaign file",
)

# rig files (issue 17): numbers that wrapped, or switched a check off, on their way to C
raw("rig", "comedi-typo.toml", "[comedi]\nai_chanel = 2\n", "did you mean [comedi] ai_channel?")
raw(
    "rig",
    "comedi-wraps.toml",
    "[comedi]\nao_subdevice = 4294967297\n",
    "[comedi] ao_subdevice = 4294967297 is outside the admissible range 0 <= x <= 255",
)
raw("rig", "duplicate-key.toml", "[watchdog]\nsamples = 4\nsamples = 5\n", "not valid TOML")
raw(
    "rig",
    "freeze-1e300.toml",
    "[inject]\nfreeze_at_s = 1e300\n",
    "[inject] freeze_at_s = 1e+300 s is outside the admissible range",
)
raw("rig", "frozen-command-1e308.toml", "[frozen]\ncommand_v = 1e308\n", "the check would be off")
raw(
    "rig",
    "frozen-tol-1e308.toml",
    "[frozen]\ntol_mm = 1e308\n",
    "[frozen] tol_mm = 1e+308 mm is outside the admissible range 0 <= x <= 10 mm",
)
raw(
    "rig",
    "margin-wider-than-stroke.toml",
    "[plant]\nstroke_mm = 50.0\nrange_margin_mm = 60.0\n",
    "is wider than the stroke (50 mm): it would switch the range check off",
)
raw(
    "rig",
    "priority-wraps.toml",
    "[scheduling]\npriority = 4294967376\n",
    "[scheduling] priority = 4294967376 is outside the admissible range 0 <= x <= 99",
)
raw("rig", "ramp-inf.toml", "[safe]\nramp_v_s = inf\n", "[safe] ramp_v_s must be a finite number")
raw(
    "rig",
    "ramp-time-10s.toml",
    "[safe]\nramp_time_s = 10\n",
    "[safe] ramp_time_s = 10 s is outside the admissible range 0.001 <= x <= 2 s",
)
raw(
    "rig",
    "stall-an-hour.toml",
    "[watchdog]\nstall_ms = 3600000\n",
    "[watchdog] stall_ms = 3.6e+06 ms is outside the admissible range 0 <= x <= 1000 ms",
)
raw(
    "rig",
    "range-margin-1e308.toml",
    "[plant]\nrange_margin_mm = 1e308\n",
    "[plant] range_margin_mm = 1e+308 mm is outside the admissible range 0 <= x <= 1000 mm",
)
raw(
    "rig",
    "rate-1e308.toml",
    "[plant]\nrate_max_mm_s = 1e308\n",
    "[plant] rate_max_mm_s = 1e+308 mm/s is outside the admissible range 1 <= x <= 10000 mm/s",
)
raw("rig", "spec-as-rig.toml", "[spec]\nx=1\n[law]\nk=[1]\n", "this is a controller spec, not a rig file")
raw("rig", "wachdog.toml", "[wachdog]\nsamples = 3\n", "did you mean [watchdog]?")
raw(
    "rig",
    "watchdog-2-32-plus-4.toml",
    "[watchdog]\nsamples = 4294967300\n",
    "[watchdog] samples = 4294967300 samples is outside the admissible range 0 <= x <= 1000",
)
raw(
    "rig",
    "watchdog-2-32.toml",
    "[watchdog]\nsamples = 4294967296\n",
    "[watchdog] samples = 4294967296 samples is outside the admissible range 0 <= x <= 1000",
)

(C / "expected.toml").write_text(
    "# The bad inputs found while working on the input checks, one file each, and a fragment of the\n"
    "# one-line message each must give (tests/test_inputs_corpus.py loads every one).\n\n" + tomli_w.dumps(expected)
)
print(sum(len(v) for v in expected.values()), "corpus files")
