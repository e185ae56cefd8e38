"""The campaign engine: file checks, plan, store, resume after a kill, failing runs, agreement with simulate."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ehatrack.campaign import campaign_from_dict, load_campaign, load_runs, make_executor, run_campaign
from ehatrack.campaign.distributions import DISTRIBUTIONS, make_distribution
from ehatrack.campaign.plan import make_plan
from ehatrack.cli import main
from ehatrack.design.api import DesignParams, design
from ehatrack.errors import EhatrackError
from ehatrack.experiment.metrics import tracking_metrics
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate
from ehatrack.twin import TwinPlant, default_params

ROOT = Path(__file__).resolve().parents[1]
SHORT = {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0}


def small(**extra) -> dict:
    """A 2 controllers x 3 supply pressures x 2 draws campaign on a 4 s trajectory (24 runs)."""
    d = {
        "campaign": {"name": "t", "seed": 5, "draws": 2},
        "trajectory": dict(SHORT),
        "controllers": {
            "DSMC-BL": {"design": "dsmc", "switching": "boundary", "boundary": 2.0},
            "LQR+DOB": {"design": "lqr", "disturbance_noise": 0.01},
        },
        "grid": {"supply_bar": {"values": [60.0, 80.0, 100.0], "unit": "bar"}},
        "random": {
            "mass": {"params": ["mass_kg"], "dist": "uniform", "low": 0.8, "high": 1.4, "relative": True},
            "friction": {
                "params": ["coulomb_n", "static_n"],
                "dist": "lognormal",
                "median": 1.0,
                "sigma": 0.3,
                "relative": True,
            },
        },
        "metrics": {"names": ["rmse", "rmse_true", "worst_sse", "mean_sse", "max_error", "control_tv", "u_rms"]},
    }
    for k, v in extra.items():
        d[k] = v
    return d


# --- the file ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change, message",
    [
        ({"campaign": {"draws": 0}}, "bad.toml: campaign.draws = 0 is outside the admissible range 1 <= x <= 1000000"),
        ({"campaign": {"name": "t", "draws": 2, "sede": 1}}, "unknown key campaign.sede (did you mean campaign.seed?)"),
        ({"grdi": {}}, "unknown table [grdi] (did you mean [grid]?)"),
        (
            {"grid": {"supply": {"values": [60.0]}}},
            "grid.supply: the twin plant has no parameter supply (did you mean supply_bar?)",
        ),
        ({"grid": {"supply_bar": {"values": []}}}, "grid.supply_bar.values must have 1 to 10000 entries; got 0"),
        ({"grid": {"supply_bar": {"values": [60.0, "x"]}}}, 'grid.supply_bar.values[1] must be a number, got "x"'),
        ({"random": {"mass_kg": {"dist": "gauss", "mean": 1, "std": 1}}}, "random.mass_kg.dist must be one of"),
        (
            {"random": {"mass_kg": {"dist": "uniform", "low": 2.0, "high": 1.0}}},
            "uniform needs low < high, got low = 2",
        ),
        (
            {"random": {"mass_kg": {"dist": "normal", "mean": 20.0}}},
            "missing key random.mass_kg.std (normal takes mean, std)",
        ),
        (
            {"random": {"mass_kg": {"dist": "normal", "mean": 20.0, "std": 1.0, "hgih": 3}}},
            "did you mean random.mass_kg.high",
        ),
        (
            {"random": {"mass_kg": {"dist": "uniform", "low": 2.0, "high": 3.0, "std": 1.0}}},
            "std has no effect with dist",
        ),
        (
            {
                "grid": {"mass_kg": {"values": [20.0]}},
                "random": {"a": {"params": ["mass_kg"], "dist": "choice", "values": [1.0]}},
            },
            "random.a: mass_kg is also set by grid.mass_kg",
        ),
        ({"controllers": {"X": {"design": "mpc"}}}, 'controllers.X.design must be one of "dsmc", "lqr", "pid"'),
        ({"controllers": {"X": {"design": "dsmc", "rho": 3}}}, "unknown key controllers.X.rho"),
        (
            {"controllers": {"X": {"design": "dsmc", "grid": {"dsmc_rho": 3}}}},
            "controllers.X.grid.dsmc_rho must be a list",
        ),
        ({"controllers": {"X": {"design": "dsmc", "grid": {"rho": [3.0]}}}}, "unknown key controllers.X.grid.rho"),
        ({"controllers": {"X": "missing.toml"}}, "controllers.X.spec: no such spec file"),
        ({"controllers": {"X": {"spec": "a.toml", "design": "lqr"}}}, "controllers.X.design has no effect with spec"),
        ({"metrics": {"names": ["rmse", "itae"]}}, 'metrics.names[1] must be one of "rmse", '),
        ({"metrics": {"names": ["rmse", "rmse"]}}, "metrics.names lists rmse twice"),
        ({"trajectory": {"points": [400.0]}}, "outside the stroke"),
        (
            {"campaign": {"draws": 2, "combine": "latin"}},
            'campaign.combine must be one of "factorial", "one-at-a-time"',
        ),
        ({"campaign": {"draws": 2, "name": 3}}, "campaign.name must be a string, got 3"),
        ({"campaign": {"name": "t"}}, "missing key campaign.draws"),
        ({"campaign": {"draws": 10**6}}, "the campaign has 6,000,000 runs; one campaign takes at most 5,000,000"),
        (
            {"grid": {"supply_bar": {"values": [60.0, 0.5]}}},
            "grid.supply_bar.values set supply_bar = 0.5 bar, outside its admissible range 2 <= x <= 700 bar",
        ),
        (
            {"random": {"m": {"params": ["mass_kg"], "dist": "uniform", "low": -1.0, "high": 1.2, "relative": True}}},
            "random.m: uniform(low=-1, high=1.2) draws mass_kg = -20 kg, outside its admissible range",
        ),
        (
            {"random": {"b": {"params": ["bulk_modulus_mpa"], "dist": "normal", "mean": 1000.0, "std": 400.0}}},
            "bulk_modulus_mpa = -600 MPa (within 4 standard deviations), outside",
        ),
    ],
)
def test_malformed_file_is_refused_before_any_run(tmp_path, change, message):
    d = small()
    d.update(change)
    with pytest.raises(EhatrackError) as err:
        campaign_from_dict(d, tmp_path, "bad.toml")
    text = str(err.value)
    assert message in text and text.startswith("bad.toml") and "\n" not in text, text  # one line: file, table, key


def test_malformed_file_at_the_cli_exits_2_and_writes_nothing(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('[campaign]\ndraws = 2\n[random.mass_kg]\ndist = "uniform"\nlow = 30\nhigh = 10\n')
    assert main(["campaign", str(f), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: random.mass_kg: uniform needs low < high" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    f.write_text("[campaign\n")
    assert main(["campaign", str(f), "--out", str(tmp_path / "out")]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_the_example_shows_every_part_of_the_format_within_100_runs():
    c = load_campaign(ROOT / "examples" / "campaign.toml")
    plan = make_plan(c)
    assert len(plan.runs) <= 100
    text = (ROOT / "examples" / "campaign.toml").read_text()
    for word in (
        "[campaign]",
        "[plant.overrides]",
        "[design]",
        "[limits]",
        "[trajectories.",
        "[controllers",
        "grid = {",
        "[grid.",
        "relative = true",
        "[random.",
        "[metrics]",
        "[tune]",
        "batch",
        "combine",
        "seed",
        "draws",
    ):
        assert word in text, word
    assert {f.dist.name for f in c.random} == set(DISTRIBUTIONS)
    assert any(e.spec is not None for e in c.controllers) and any(e.design for e in c.controllers)


# --- distributions and the plan --------------------------------------------------------------


def test_distributions_draw_within_their_support_and_reproducibly():
    rng = np.random.default_rng(0)
    cases = {
        "uniform": ({"low": 2.0, "high": 3.0}, lambda x: 2 <= x <= 3),
        "loguniform": ({"low": 0.1, "high": 10.0}, lambda x: 0.1 <= x <= 10),
        "normal": ({"mean": 5.0, "std": 1.0}, np.isfinite),
        "truncnormal": ({"mean": 0.0, "std": 1.0, "low": -0.5, "high": 2.0}, lambda x: -0.5 <= x <= 2),
        "lognormal": ({"median": 2.0, "sigma": 0.5}, lambda x: x > 0),
        "choice": ({"values": [1.0, 4.0]}, lambda x: x in (1.0, 4.0)),
    }
    assert set(cases) == set(DISTRIBUTIONS)
    for name, (args, ok) in cases.items():
        d = make_distribution({"dist": name, **args}, name)
        xs = np.array([d.draw(rng) for _ in range(2000)])
        assert all(ok(x) for x in xs), name
    # moments of the ones with a closed form
    u = make_distribution({"dist": "uniform", "low": 2.0, "high": 3.0}, "u")
    xs = np.array([u.draw(rng) for _ in range(4000)])
    assert abs(xs.mean() - 2.5) < 0.02
    ln = make_distribution({"dist": "lognormal", "median": 2.0, "sigma": 0.5}, "l")
    assert abs(np.median([ln.draw(rng) for _ in range(4000)]) - 2.0) < 0.1


def test_run_ids_are_stable_and_draws_do_not_depend_on_the_rest_of_the_file():
    a = make_plan(campaign_from_dict(small()))
    b = make_plan(campaign_from_dict(small()))
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]
    assert len({r.run_id for r in a.runs}) == len(a.runs) == 2 * 3 * 2
    more = small()
    more["campaign"] = {"name": "t", "seed": 5, "draws": 3}
    c = make_plan(campaign_from_dict(more))
    assert {r.run_id for r in a.runs} < {r.run_id for r in c.runs}
    # every controller and grid point sees the same draws (common random numbers)
    draws = {}
    for r in a.runs:
        draws.setdefault(r.draw, set()).add((r.seed, r.factors["mass"], r.factors["friction"]))
    assert all(len(v) == 1 for v in draws.values())
    other = small()
    other["campaign"] = {"name": "t", "seed": 6, "draws": 2}
    assert {r.run_id for r in make_plan(campaign_from_dict(other)).runs}.isdisjoint({r.run_id for r in a.runs})


# --- runs ---------------------------------------------------------------------------------------


def _independent_metrics(row, controllers: dict) -> dict:
    """The same run by hand: the design, the twin with the row's parameters, one simulate call."""
    kind, params = controllers[row["controller"]]
    spec = design(None, kind, params, row["controller"])
    changes = {c.removeprefix("plant."): row[c] for c in row.index if c.startswith("plant.")}
    plant = TwinPlant(default_params().replace(**changes), seed=int(row["seed"]))
    traj = point_to_point(**SHORT, ts=0.005)
    res = simulate(spec, plant, traj.r, y0=traj.r[0])
    m = tracking_metrics(res, traj)
    sse = np.abs(m["sse"])
    return {
        "rmse": m["rmse"],
        "rmse_true": m["rmse_true"],
        "worst_sse": sse.max(),
        "mean_sse": sse.mean(),
        "max_error": m["max_error"],
        "control_tv": m["control_tv"],
        "u_rms": m["u_rms"],
    }


CONTROLLERS = {
    "DSMC-BL": ("dsmc", DesignParams(switching="boundary", boundary=2.0)),
    "LQR+DOB": ("lqr", DesignParams(disturbance_noise=0.01)),
}


def test_every_stored_metric_agrees_with_a_single_simulate_call(tmp_path):
    res = run_campaign(campaign_from_dict(small()), make_executor(workers=0), tmp_path, progress=False)
    df = load_runs(tmp_path)
    assert len(df) == res.runs == 2 * 3 * 2 and df["error"].isna().all()
    assert list(df.columns[:9]) == [
        "run_id",
        "campaign",
        "controller",
        "trajectory",
        "point",
        "draw",
        "seed",
        "spec_hash",
        "ehatrack_version",
    ]
    for col in ("factor.supply_bar", "factor.mass", "plant.mass_kg", "plant.coulomb_n", "design.switching"):
        assert col in df
    nominal = default_params()
    assert np.allclose(df["plant.mass_kg"], nominal.mass_kg * df["factor.mass"])
    assert np.allclose(df["plant.static_n"], nominal.static_n * df["factor.friction"])
    for _, row in df.iloc[[0, 3, 6, 11]].iterrows():
        expect = _independent_metrics(row, CONTROLLERS)
        for k, v in expect.items():
            assert row[k] == pytest.approx(v, rel=1e-12, abs=1e-12), (row["controller"], k)
    # what a user reads back with pandas alone is the same table
    assert len(pd.read_parquet(tmp_path / "runs.parquet")) == len(df)
    assert (tmp_path / "report.md").is_file() and (tmp_path / "report.html").is_file()
    md = (tmp_path / "report.md").read_text()
    assert "Worst cases" in md and "moves which metric most" in md and "supply_bar" in md


def test_linear_plant_non_idealities_and_a_failing_run():
    d = {
        "campaign": {"name": "lin", "draws": 2},
        "plant": {"kind": "linear"},
        "trajectory": dict(SHORT),
        "controllers": {"LQR": {"design": "lqr"}, "BAD": {"design": "dsmc", "switching": "boundary"}},
        "grid": {"gain": {"values": [0.8, 1.2]}},
        "random": {"noise_std": {"dist": "uniform", "low": 0.01, "high": 0.1}},
    }
    res = run_campaign(campaign_from_dict(d), progress=False)
    df = res.frame
    assert res.runs == 8 and res.failed == 4
    bad = df[df["controller"] == "BAD"]
    assert bad["error"].str.contains("boundary layer needs a positive width").all() and bad["rmse"].isna().all()
    row = df[df["controller"] == "LQR"].iloc[-1]
    model = design(None, "lqr").model
    plant = LinearPlant(
        type(model)(model.num * row["plant.gain"], model.den, model.ts),
        0.1,
        row["plant.noise_std"],
        0.0,
        int(row["seed"]),
    )
    traj = point_to_point(**SHORT, ts=0.005)
    r = simulate(design(None, "lqr", None, "LQR"), plant, traj.r, y0=traj.r[0])
    assert row["rmse"] == pytest.approx(tracking_metrics(r, traj)["rmse"], rel=1e-12)


def test_a_failing_plant_is_stored_with_its_error_and_the_others_run(tmp_path):
    d = small()
    # each value lies in the plausible range (the file is accepted), but 2 bar cannot move the piston
    d["grid"] = {"supply_bar": {"values": [80.0, 2.0]}}
    del d["random"]["friction"]  # the nominal static friction (260 N) against the 241 N that 2 bar can push
    res = run_campaign(campaign_from_dict(d), make_executor(workers=0), tmp_path, progress=False)
    df = load_runs(tmp_path)
    failed = df[df["error"].notna()]
    assert res.failed == len(failed) == 4 and (failed["factor.supply_bar"] == 2.0).all()
    assert failed["error"].str.contains("the piston could not move").all()
    assert df[df["error"].isna()]["rmse"].notna().all() and len(df) == 8


def test_an_existing_store_needs_resume_and_resume_skips_everything_stored(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text(
        '[campaign]\nname = "r"\ndraws = 2\n[trajectory]\npoints = [60.0, 110.0]\nstart = 60.0\nduration = 4.0\n'
        'transition = 1.0\n[controllers]\nLQR = { design = "lqr" }\n[grid.supply_bar]\nvalues = [70.0, 90.0]\n'
    )
    out = tmp_path / "out"
    assert main(["campaign", str(f), "--out", str(out), "--workers", "0", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["runs"], s["done"], s["failed"], s["skipped"]) == (4, 4, 0, 0)
    assert main(["campaign", str(f), "--out", str(out), "--workers", "0"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["campaign", str(f), "--out", str(out), "--workers", "0", "--resume", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["runs"], s["done"], s["skipped"]) == (4, 0, 4)
    assert main(["campaign", str(f), "--out", str(out), "--workers", "0", "--resume"]) == 0
    said = capsys.readouterr().out
    assert "4 stored before, 0 failed, 0 failed quality (nothing left to run)" in said and "runs/s" not in said
    # a grown file runs only what is new
    f.write_text(f.read_text().replace("values = [70.0, 90.0]", "values = [70.0, 90.0, 110.0]"))
    assert main(["campaign", str(f), "--out", str(out), "--workers", "0", "--resume", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["runs"], s["done"], s["skipped"]) == (6, 2, 4)
    assert len(load_runs(out)) == 6


@pytest.mark.slow
def test_resume_after_a_kill_mid_campaign(tmp_path):
    # 120 runs (~15 ms each on a quiet machine): the signal must come while it runs, however fast
    total = 120
    f = tmp_path / "c.toml"
    f.write_text(
        '[campaign]\nname = "kill"\ndraws = 60\nbatch = 1\n[trajectory]\npoints = [60.0, 110.0, 80.0]\n'
        "start = 60.0\nduration = 60.0\n[controllers]\n"
        'DSMC = { design = "dsmc" }\nLQR = { design = "lqr" }\n'
        '[random.mass_kg]\ndist = "uniform"\nlow = 15.0\nhigh = 30.0\n'
    )
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "ehatrack", "campaign", str(f), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if len(list((out / "runs.parquet").glob("part-*.parquet"))) >= 3:
                break
            assert proc.poll() is None, "the campaign ended before it could be killed"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
    stored = load_runs(out)
    assert 3 <= len(stored) < total, "killed mid-campaign"
    # resume: the stored runs are skipped, the rest run, nothing is duplicated
    res = run_campaign(load_campaign(f), make_executor(workers=0), out, resume=True, progress=False)
    assert res.skipped == len(stored) and res.done == total - len(stored)
    df = load_runs(out)
    assert len(df) == total and df["run_id"].is_unique and df["error"].isna().all()
    # and the rows are those of a campaign that was never killed
    fresh = run_campaign(load_campaign(f), progress=False).frame.set_index("run_id")
    merged = df.set_index("run_id").loc[fresh.index]
    assert np.array_equal(merged["rmse"].to_numpy(), fresh["rmse"].to_numpy())


#: ``python -m ehatrack`` with Python's own SIGINT handler installed whatever the parent ignored.
_WITH_CTRL_C = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from ehatrack.cli import main; sys.exit(main(sys.argv[1:]))"
)


@pytest.mark.slow
def test_ctrl_c_mid_campaign_says_how_to_resume_and_resume_finishes(tmp_path):
    # 120 runs (~15 ms each on a quiet machine): the signal must come while it runs, however fast
    total = 120
    f = tmp_path / "c.toml"
    f.write_text(
        '[campaign]\nname = "stop"\ndraws = 60\nbatch = 1\n[trajectory]\npoints = [60.0, 110.0, 80.0]\n'
        "start = 60.0\nduration = 60.0\n[controllers]\n"
        'DSMC = { design = "dsmc" }\nLQR = { design = "lqr" }\n'
        '[random.mass_kg]\ndist = "uniform"\nlow = 15.0\nhigh = 30.0\n'
    )
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # Ctrl-C's handler in the child even when this test runs in a background job, whose children
    # inherit SIGINT ignored (as in `make test &` or under nohup): what is tested is a terminal's Ctrl-C
    cmd = [sys.executable, "-c", _WITH_CTRL_C, "campaign", str(f), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((out / "runs.parquet").glob("part-*.parquet"))) < 2:
            assert proc.poll() is None, "the campaign ended before it could be interrupted"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C on a terminal sends: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and lines[-1] == "ehatrack: interrupted", err
    stored = load_runs(out)
    assert 2 <= len(stored) < total
    told = f"stop: {len(stored)} of {total} runs stored in {out / 'runs.parquet'}; the same command with --resume"
    assert told in err
    res = run_campaign(load_campaign(f), make_executor(workers=0), out, resume=True, progress=False)
    assert res.skipped == len(stored) and res.done == total - len(stored) and len(load_runs(out)) == total


def test_local_worker_processes_give_the_serial_rows(tmp_path):
    c = campaign_from_dict(small())
    serial = run_campaign(c, make_executor(workers=0), progress=False).frame
    with make_executor(workers=2) as ex:
        local = run_campaign(c, ex, tmp_path, progress=False).frame
    assert ex.slots == 2 and local["worker"].nunique() >= 1
    cols = ["run_id", *c.metrics]
    pd.testing.assert_frame_equal(serial[cols], local[cols])


def test_workers_option_is_checked():
    with pytest.raises(EhatrackError, match="--workers"):
        make_executor(workers=-1)
    with pytest.raises(EhatrackError, match="drop --workers"):
        make_executor("tcp://127.0.0.1:1", 2)


@pytest.mark.slow
def test_a_killed_worker_process_costs_no_run(tmp_path):
    import threading

    from ehatrack.campaign.executors import LocalExecutor

    c = campaign_from_dict({**small(), "campaign": {"name": "t", "seed": 5, "draws": 4, "batch": 1}})
    ex = LocalExecutor(1)
    out: dict = {}
    t = threading.Thread(target=lambda: out.update(res=run_campaign(c, ex, tmp_path, progress=False)))
    t.start()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((tmp_path / "runs.parquet").glob("part-*.parquet"))) < 2:
            time.sleep(0.02)
        pool = ex._pool  # the pool's worker processes: kill one as the OOM killer would
        assert pool is not None
        os.kill(next(iter(pool._processes)), signal.SIGKILL)
    finally:
        t.join(180)
        ex.close()
    res = out["res"]
    assert res.failed == 0 and res.done == res.runs == 24
    assert len(load_runs(tmp_path)) == 24
