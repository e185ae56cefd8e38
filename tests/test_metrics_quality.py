"""Metrics over their window against direct computations on the log, and the quality status of a run."""

import numpy as np
import pytest

from ehatrack.campaign import campaign_from_dict, run_campaign
from ehatrack.campaign.metrics import METRICS, QUALITY_COLUMN, compute_metrics
from ehatrack.design.api import DesignParams, design
from ehatrack.experiment.metrics import OSCILLATION_MM, QUALITY_STATUSES, run_quality, tracking_metrics
from ehatrack.experiment.plant_config import PlantConfig, build_plant
from ehatrack.experiment.trajectory import paper_trajectory, point_to_point
from ehatrack.reporting.tables import cell_text
from ehatrack.runtime.simulate import SimulationResult, simulate


def _twin_run(name="LQR", **overrides):
    traj = point_to_point([60.0, 110.0, 80.0], start=60.0, duration=12.0, transition=1.0, ts=0.005)
    spec = design(None, name.lower(), DesignParams(), name)
    res = simulate(spec, build_plant(PlantConfig(kind="twin", overrides=overrides)), traj.r, y0=traj.r[0])
    return res, traj


def test_every_metric_over_its_window_against_a_direct_computation_on_the_log():
    res, traj = _twin_run()
    win = (2.5, 9.0)
    m = tracking_metrics(res, traj, win)
    # the log, cut by hand: samples with 2.5 <= t < 9.0
    t = res.time
    idx = [k for k in range(t.size) if win[0] <= t[k] < win[1]]
    e = [res.r[k] - res.y[k] for k in idx]
    et = [res.r[k] - res.y_true[k] for k in idx]
    u = [res.u[k] for k in idx]
    assert m["rmse_window"] == [2.5, 9.0]
    assert m["rmse"] == pytest.approx(np.sqrt(sum(x * x for x in e) / len(e)), rel=1e-12)
    assert m["rmse_true"] == pytest.approx(np.sqrt(sum(x * x for x in et) / len(et)), rel=1e-12)
    assert m["max_error"] == max(abs(x) for x in e)
    assert m["max_error_true"] == max(abs(x) for x in et)
    assert m["control_tv"] == pytest.approx(sum(abs(u[i + 1] - u[i]) for i in range(len(u) - 1)), rel=1e-12)
    assert m["u_rms"] == pytest.approx(np.sqrt(sum(x * x for x in u) / len(u)), rel=1e-12)
    assert m["saturated_fraction"] == sum(res.u_raw[k] != res.u[k] for k in idx) / len(idx)
    # steady-state errors: a hold inside the window is its mean, a hold outside is NaN
    for (a, b), sse in zip(traj.hold_windows, m["sse"], strict=True):
        if a >= win[0] and b <= win[1]:
            sel = [k for k in idx if a - 1e-9 <= t[k] < b - 1e-9]
            assert sse == pytest.approx(sum(res.r[k] - res.y[k] for k in sel) / len(sel), rel=1e-12)
        else:
            assert np.isnan(sse)
    assert list(np.isfinite(m["sse"])) == [True, True, False]  # holds 3-4 s and 7-8 s inside, 11-12 s not
    # the window matters: the whole run differs in every accumulated metric
    whole = tracking_metrics(res, traj)
    assert whole["control_tv"] > m["control_tv"] and whole["rmse_window"] == [0.0, pytest.approx(12.0)]
    # the campaign's numbers are the same ones
    c = compute_metrics(res, traj, list(METRICS), win)
    for name in ("rmse", "rmse_true", "max_error", "max_error_true", "control_tv", "u_rms", "saturated_fraction"):
        assert c[name] == m[name]
    assert c[QUALITY_COLUMN] == "ok"


def test_true_max_error_leaves_the_sensor_noise_out():
    res, traj = _twin_run(noise_mm=0.05)
    m = tracking_metrics(res, traj)
    assert m["max_error_true"] < m["max_error"]
    assert m["max_error_true"] == np.max(np.abs(res.r - res.y_true))


def test_an_oscillating_pid_is_flagged():
    """The paper's PID gains on a bench with 120 bar supply limit-cycle at several mm (the ripple is measured)."""
    res, traj = _twin_run("PID", supply_bar=120.0)
    q = run_quality(res, traj)
    assert q.status == "oscillating" and q.hold_ripple > 4 * OSCILLATION_MM, q
    assert "ripples" in q.describe()
    nominal, traj = _twin_run("PID")
    ok = run_quality(nominal, traj)
    assert ok.status == "ok" and ok.hold_ripple < 0.05 * OSCILLATION_MM


def test_diverged_and_saturated_runs_by_construction():
    traj = paper_trajectory()
    n = traj.r.size
    z = np.zeros(n)

    def run(y, u, u_raw):
        return SimulationResult(traj.time, traj.r, y, y, u, u_raw, z, z, "X")

    assert run_quality(run(traj.r + np.linspace(0, 400.0, n), z, z), traj).status == "diverged"
    y = traj.r.copy()
    y[-1] = np.nan
    assert run_quality(run(y, z, z), traj).status == "diverged"
    assert run_quality(run(traj.r, np.full(n, 10.0), np.full(n, 12.0)), traj).status == "saturated"
    # a clean sine ripple of 1 mm amplitude in every hold: rms 0.707 mm > 0.5 mm
    ripple = np.sin(2 * np.pi * 2.0 * traj.time)
    assert run_quality(run(traj.r + ripple, z, z), traj).status == "oscillating"
    assert run_quality(run(traj.r + 0.5 * ripple, z, z), traj).status == "ok"
    assert set(QUALITY_STATUSES) == {"ok", "oscillating", "saturated", "diverged"}


def test_campaign_counts_failed_quality_runs_apart_from_errors(tmp_path):
    d = {
        "campaign": {"name": "q", "draws": 1},
        "trajectory": {"points": [60.0, 110.0, 80.0], "start": 60.0, "duration": 12.0, "transition": 1.0},
        "controllers": {"PID": {"design": "pid"}},
        "grid": {"supply_bar": {"values": [80.0, 120.0], "unit": "bar"}},
        "metrics": {"names": ["rmse_true", "max_error_true", "hold_ripple"]},
    }
    res = run_campaign(campaign_from_dict(d), out=tmp_path, progress=False)
    df = res.frame
    assert res.failed == 0 and res.failed_quality == 1
    assert list(df.sort_values("factor.supply_bar")[QUALITY_COLUMN]) == ["ok", "oscillating"]
    assert res.summary()["failed_quality"] == 1
    md = (tmp_path / "report.md").read_text()
    assert "0 failed with an error, 1 failed quality" in md
    assert "| PID | 2 | 1 | 1 |" in md  # controller, ran, ok, oscillating


def test_small_numbers_keep_their_digits():
    assert cell_text(2e-13) == "2e-13"
    assert cell_text(1.234e-5) == "1.23e-05"
    assert cell_text(0.0) == "0.0000" and cell_text(0.12345) == "0.1235" and cell_text(3.0, 1) == "3.0"
