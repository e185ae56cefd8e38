"""``ehatrack tune``: the [tune] table's checks, a small tuning, its files and its resume."""

import json
import math

import pytest

from ehatrack.campaign import campaign_from_dict
from ehatrack.campaign.tune import tune, tune_settings
from ehatrack.cli import main
from ehatrack.errors import EhatrackError
from ehatrack.spec.files import load_spec

CAMPAIGN = {
    "campaign": {"name": "tiny", "seed": 2, "draws": 2},
    "plant": {"kind": "linear"},
    "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
    "controllers": {"DSMC-BL": {"design": "dsmc", "switching": "boundary", "boundary": 2.0}, "LQR": {"design": "lqr"}},
    "random": {
        "noise_std": {"dist": "uniform", "low": 0.01, "high": 0.08},
        "gain": {"dist": "uniform", "low": 0.8, "high": 1.25},
    },
    "metrics": {"names": ["rmse", "worst_sse", "control_tv"]},
}
TUNE = {
    "controller": "DSMC-BL",
    "trials": 6,
    "seed": 1,
    "tv_weight": 1e-3,
    "params": {"dsmc_rho": {"low": 20.0, "high": 400.0, "log": True}, "boundary": {"low": 0.5, "high": 6.0}},
}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"controler": "DSMC-BL"}, "unknown key tune.controler (did you mean tune.controller?)"),
        ({"controller": "PID"}, "tune.controller = 'PID' is not a designed controller of [controllers] (DSMC-BL, LQR)"),
        ({"params": {}}, "tune.params must give at least one design parameter"),
        ({"params": {"rho": {"low": 1.0, "high": 2.0}}}, "tune.params.rho: rho is not a tunable design parameter"),
        ({"params": {"dsmc_rhoo": {"low": 1.0, "high": 2.0}}}, "(did you mean tune.params.dsmc_rho?)"),
        ({"params": {"dsmc_rho": {"low": 3.0, "high": 2.0}}}, "tune.params.dsmc_rho: needs low < high, got low = 3"),
        ({"params": {"dsmc_rho": {"low": 0.0, "high": 2.0, "log": True}}}, "a log scale needs low > 0"),
        ({"params": {"dsmc_rho": {"low": -5.0, "high": 2.0}}}, "tune.params.dsmc_rho.low = -5 1/s is outside"),
        ({"params": {"dsmc_rho": {"low": 1.0}}}, "missing key tune.params.dsmc_rho.high"),
        ({"params": {"dsmc_rho": {"low": 1.0, "hihg": 2.0}}}, "did you mean tune.params.dsmc_rho.high?"),
        ({"params": {"dsmc_rho": {"low": "1", "high": 2.0}}}, "write it without quotes"),
        ({"params": {"switching": {"low": 1.0, "high": 2.0}}}, "tune.params.switching is a choice: give"),
        ({"params": {"switching": {"choices": ["sign", "sing"]}}}, 'did you mean "sign"?'),
        ({"params": {"dsmc_rho": {"choices": ["a"]}}}, "dsmc_rho is a number; give low and high"),
        ({"metric": "itae"}, 'tune.metric must be one of "rmse"'),
        ({"metric": "u_rms"}, "tune.metric = 'u_rms' is not among the campaign's metrics.names"),
        ({"cost": "median"}, 'tune.cost must be one of "max", "p95", "mean"; got "median"'),
        ({"trials": 0}, "tune.trials = 0 is outside the admissible range 1 <= x <= 100000"),
        ({"trials": True}, "tune.trials must be an integer, got true"),
        ({"seed": 2**40}, "Optuna's sampler takes 32-bit seeds"),
        ({"tv_weight": -1.0}, "tune.tv_weight = -1 metric/V is outside the admissible range"),
    ],
)
def test_bad_tune_tables_are_refused_before_any_run(change, message):
    campaign = campaign_from_dict(CAMPAIGN)
    with pytest.raises(EhatrackError) as err:
        tune_settings({**TUNE, **change}, campaign, "t.toml")
    text = str(err.value)
    assert message in text and text.startswith("t.toml: ") and "\n" not in text, text
    with pytest.raises(EhatrackError, match=r"\[tune\] table"):
        tune_settings({}, campaign, "t.toml")


def test_a_small_tuning_starts_from_the_design_and_never_ends_worse(tmp_path):
    campaign = campaign_from_dict(CAMPAIGN)
    settings = tune_settings(TUNE, campaign)
    res = tune(campaign, settings, out=tmp_path, progress=False)
    assert len(res.trials) == 6 and res.runs == (6 + 2) * 2  # trials, then the start and the best side by side
    # trial 0 is the campaign's own design; the best is at least as good
    first = res.trials[0]
    assert (first["dsmc_rho"], first["boundary"]) == (200.0, 2.0)
    assert res.best["cost"] <= first["cost"]
    assert all(20.0 <= t["dsmc_rho"] <= 400.0 and 0.5 <= t["boundary"] <= 6.0 for t in res.trials)
    costs = [t["cost"] for t in res.trials]
    assert len(set(costs)) > 1 and all(math.isfinite(c) for c in costs)
    # the cost is the worst RMSE plus the TV term, recomputed from the comparison of the best
    tuned = next(r for r in res.comparison if "(tuned)" in r["controller"])
    assert tuned["cost"] == pytest.approx(tuned["max rmse"] + 1e-3 * tuned["mean control_tv"])
    assert tuned["cost"] == pytest.approx(res.best["cost"])
    spec = load_spec(tmp_path / "best_spec.toml")
    assert spec.boundary == pytest.approx(res.best["boundary"])
    assert (tmp_path / "tune.html").is_file() and "Comparison" in (tmp_path / "tune.md").read_text()
    # resume: the seeded sampler asks the same trials again and finds every run stored
    again = tune(campaign, settings, out=tmp_path, resume=True, progress=False)
    assert again.skipped == again.runs and again.best == res.best


def test_tune_cli(tmp_path, capsys):
    f = tmp_path / "t.toml"
    f.write_text(
        '[campaign]\nname = "cli"\ndraws = 2\n[plant]\nkind = "linear"\n'
        "[trajectory]\npoints = [60.0, 110.0]\nstart = 60.0\nduration = 4.0\ntransition = 1.0\n"
        '[controllers.LQR]\ndesign = "lqr"\n[random.noise_std]\ndist = "uniform"\nlow = 0.01\nhigh = 0.05\n'
        "[tune]\ntrials = 3\n[tune.params]\nlqr_r = { low = 1.0, high = 100.0, log = true }\n"
    )
    assert main(["tune", str(f), "--out", str(tmp_path / "o"), "--workers", "0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["trials"] == 3 and doc["controller"] == "LQR"
    names = {r["controller"] for r in doc["comparison"]}
    assert {"DSMC", "LQR", "PID", "DSMC+DOB", "LQR+DOB", "LQR (start)", "LQR (tuned)"} <= names
    assert (tmp_path / "o" / "best_spec.toml").is_file()
    # on the console: the cost said once, then one aligned row per design; the baselines show progress
    assert main(["tune", str(f), "--out", str(tmp_path / "o2"), "--workers", "0"]) == 0
    said = capsys.readouterr()
    assert "on the same plants; cost = max rmse" in said.out and said.out.count("cost = ") == 1
    assert "LQR (tuned)" in said.out and "mean control_tv" in said.out
    assert "cli: baselines: " in said.err and said.err.count("runs/s") == said.err.count("\n") - 1
    f.write_text(f.read_text().replace("[tune]\n", "[tune]\nwho = 1\n"))
    assert main(["tune", str(f), "--out", str(tmp_path / "p")]) == 2
    assert "t.toml: unknown key tune.who (valid keys: controller, trials" in capsys.readouterr().err


def test_the_example_says_the_syntax_tune_params_reads():
    # the example's [tune.params] comment said "name = [low, high]" where the syntax is a table
    import tomllib
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "examples" / "campaign.toml").read_text()
    comment = next(ln for ln in text.splitlines() if ln.startswith("[tune.params]")).split("#", 1)[1]
    form = comment[comment.index("NAME = ") + len("NAME = ") : comment.index("}") + 1]
    entry = tomllib.loads("dsmc_rho = " + form.replace("LOW", "20.0").replace("HIGH", "400.0"))
    campaign = campaign_from_dict(CAMPAIGN)
    settings = tune_settings({**TUNE, "params": entry}, campaign, "t.toml")
    assert [(p.name, p.low, p.high, p.log) for p in settings.params] == [("dsmc_rho", 20.0, 400.0, True)]
