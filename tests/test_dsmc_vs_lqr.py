"""``ehatrack study dsmc-vs-lqr``: the move/hold metrics against a hand count, the paired statistics
against direct computations, and the whole study on a few short draws through the CLI."""

import json

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design
from ehatrack.experiment.metrics import MOVE_SETTLE_S, move_mask, tracking_metrics
from ehatrack.experiment.plant_config import PlantConfig, build_plant
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.model.discrete import paper_model
from ehatrack.runtime.simulate import simulate
from ehatrack.study.dsmc_vs_lqr import compare_pair, paired_stats, verdict


def test_moves_and_holds_against_a_hand_count():
    traj = point_to_point([30.0, 10.0, 60.0], start=20.0, duration=15.0, transition=1.0, ts=0.005)
    mask = move_mask(traj.r, traj.ts)
    # by hand: a sample moves when the reference differs from the sample before, and for 1 s after
    settle = round(MOVE_SETTLE_S / traj.ts)
    last, expect = -(10**9), []
    for k in range(traj.r.size):
        before = traj.r[k - 1] if k else traj.r[1]
        if traj.r[k] != before:
            last = k
        expect.append(k - last <= settle)
    assert mask.tolist() == expect
    # three moves of 1 s transition + 1 s settle each (the first starts at t = 0)
    starts = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int)])) == 1)
    assert starts.size == 3 and np.allclose(traj.time[starts], [0.0, 5.0, 10.0], atol=traj.ts)
    assert mask.sum() * traj.ts == pytest.approx(3 * 2.0, abs=4 * traj.ts)

    spec = design(paper_model(), "dsmc")
    plant = build_plant(PlantConfig(kind="linear", deadband=0.2, noise_std=0.02, seed=3))
    res = simulate(spec, plant, traj.r, y0=traj.r[0])
    m = tracking_metrics(res, traj, (2.0, 14.0))
    sel = (res.time >= 2.0) & (res.time < 14.0)
    e = res.r - res.y_true
    for phase, ph in (("move", mask), ("hold", ~mask)):
        s = sel & ph
        assert m[f"{phase}_rmse_true"] == pytest.approx(np.sqrt(np.mean(e[s] ** 2)))
        assert m[f"{phase}_max_error_true"] == pytest.approx(np.max(np.abs(e[s])))
        tv = sum(abs(res.u[k] - res.u[k - 1]) for k in range(1, res.u.size) if s[k] and s[k - 1])
        assert m[f"{phase}_control_tv"] == pytest.approx(tv)
    # the phases split the window: squared errors add up; a switching law spends TV in both
    n_move, n_hold = np.count_nonzero(sel & mask), np.count_nonzero(sel & ~mask)
    total = (n_move * m["move_rmse_true"] ** 2 + n_hold * m["hold_rmse_true"] ** 2) / (n_move + n_hold)
    assert total == pytest.approx(m["rmse_true"] ** 2)
    assert m["max_error_true"] == pytest.approx(max(m["move_max_error_true"], m["hold_max_error_true"]))
    assert 0 < m["move_control_tv"] + m["hold_control_tv"] <= m["control_tv"]


def test_paired_statistics_against_direct_computation():
    rng = np.random.default_rng(5)
    b = rng.lognormal(-4.0, 0.3, 200)
    a = 0.7 * b * rng.lognormal(0.0, 0.05, 200)  # DSMC better in every draw, by about 30 %
    s = paired_stats(a, b, seed=1)
    assert s["n"] == 200 and s["a_better"] == 1.0 and verdict(s) == "DSMC"
    assert s["a"]["median"] == pytest.approx(np.median(a)) and s["b"]["worst"] == pytest.approx(b.max())
    assert s["diff"]["median"] == pytest.approx(np.median(a - b))
    assert s["diff"]["p95"] == pytest.approx(np.percentile(a, 95) - np.percentile(b, 95))
    assert s["diff"]["worst"] == pytest.approx(a.max() - b.max())
    lo, hi = s["diff"]["median_ci"]
    assert lo < s["diff"]["median"] < hi < 0
    lo, hi = s["a"]["p95_ci"]
    assert lo <= s["a"]["p95"] <= hi
    assert s["ratio_median"] == pytest.approx(np.median(a / b))
    assert s["wilcoxon_p"] < 1e-10 and s["a_better_ci"][0] > 0.95
    # the other way round, and a tie: the interval of the median paired difference decides
    assert verdict(paired_stats(b, a, seed=1)) == "LQR"
    c = b + rng.normal(0.0, 0.2 * b.std(), 200)
    t = paired_stats(c, b, seed=1)
    assert verdict(t) == "tie" and t["diff"]["median_ci"][0] < 0 < t["diff"]["median_ci"][1]
    # NaN draws are dropped in pairs; arrays of different length are an error
    a2 = a.copy()
    a2[:10] = np.nan
    assert paired_stats(a2, b, seed=1)["n"] == 190
    with pytest.raises(ValueError):
        paired_stats(a[:5], b, seed=1)


def test_pairs_are_paired_by_draw_and_leave_out_runs_that_did_not_track():
    import pandas as pd

    rows = []
    for d in range(6):
        rows.append({"controller": "D", "draw": d, "error": None, "quality": "ok", "x": 1.0 + d})
        rows.append({"controller": "L", "draw": 5 - d, "error": None, "quality": "ok", "x": 2.0 + (5 - d)})
    rows[0]["quality"] = "oscillating"  # D's draw 0
    p = compare_pair(pd.DataFrame(rows), "D", "L", metrics=("x",))
    assert p["draws"] == 5 and p["failed"] == {"D": 1, "L": 0}
    # every remaining draw: D = 1 + d against L = 2 + d, so the paired difference is -1 exactly
    assert p["metrics"]["x"]["diff"]["median"] == -1.0 and p["metrics"]["x"]["a_better"] == 1.0


CAMPAIGN = """
[campaign]
name = "small"
seed = 4
draws = 1000
[plant]
kind = "twin"
[design]
observer = "kalman"
sensor_noise = 0.03
[trajectories.short]
points = [60.0, 20.0, 50.0]
start = 40.0
duration = 18.0
transition = 1.5
[controllers.LQR]
design = "lqr"
[random.overlap]
dist = "uniform"
low = 0.01
high = 0.03
[random.noise_mm]
dist = "uniform"
low = 0.01
high = 0.03
[tune]
trials = 3
[tune.params]
lqr_r = { low = 1.0, high = 100.0, log = true }
"""


def test_the_study_through_the_cli(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    out = tmp_path / "o"
    argv = ["study", "dsmc-vs-lqr", str(f), "--trials", "2", "--tune-draws", "2", "--draws", "4"]
    assert main([*argv, "--workers", "0", "--out", str(out), "--quiet"]) == 0
    said = capsys.readouterr()
    assert said.out.startswith("as the paper designs them (Table I): lower true RMSE ")
    assert "DSMC+DOB+comp (tuned) against LQR+DOB+comp (tuned), each tuned with the same budget" in said.out
    doc = json.loads((out / "dsmc_vs_lqr.json").read_text())
    assert set(doc["pairs"]) == {"paper", "dob", "tuned"}
    assert doc["settings"]["compare_seed"] == 1004 and doc["settings"]["tune_seed"] == 4
    for pair in doc["pairs"].values():
        assert pair["draws"] == 4 and pair["findings"]
        assert pair["metrics"]["control_tv"]["a"]["median"] > 0
    # the same budget for both families; the DSMC keeps switching
    assert {t["trials"] for t in doc["tuned"].values()} == {2}
    assert doc["tuned"]["DSMC+DOB+comp"]["best"]["dsmc_rho"] >= 20.0
    # the switching pairs with a disturbance estimate are drawn on the draw of their median paired difference
    assert set(doc["traces"]) == {"dob", "tuned"} and all(0 <= d < 4 for d in doc["traces"].values())
    for name in ("report.html", "report.md", "dsmc_vs_lqr.png", "dsmc_vs_lqr_move.png"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "tune-dsmc" / "best_spec.toml").is_file() and (out / "compare" / "runs.parquet").exists()
    # the findings are numbers of the tables: the tuned pair's true RMSE medians as the report prints them
    st = doc["pairs"]["tuned"]["metrics"]["rmse_true"]
    assert f"median {st['a']['median']:.4f} against {st['b']['median']:.4f} mm" in doc["pairs"]["tuned"]["findings"][1]
    # resumed: every run is found stored, the same answer
    assert main([*argv, "--workers", "0", "--out", str(out), "--resume", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["pairs"]["tuned"]["metrics"] == doc["pairs"]["tuned"]["metrics"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--draws", "2"], "--draws must be between 3 and"),
        (["--trials", "0"], "--trials must be between 1 and"),
        (["--workers", "-1"], "--workers must be >= 0"),
    ],
)
def test_bad_options_are_one_line(tmp_path, capsys, extra, message):
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    assert main(["study", "dsmc-vs-lqr", str(f), "--out", str(tmp_path / "o"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_a_campaign_without_random_benches_is_refused(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN.split("[random.overlap]")[0])
    assert main(["study", "dsmc-vs-lqr", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "c.toml: the study needs random bench variations" in err and err.count("\n") == 1
