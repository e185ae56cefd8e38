"""The reports of ``ehatrack run`` (C loop) and ``ehatrack realtime`` (Python loop): HTML in headless
Chromium, figures, progress.

The numbers in the pages are checked against the streamed logs read back with the standard
library (``csv`` and ``statistics``), not with the report's own code.  Latency itself is never
asserted: CI runs on a shared 2-core machine.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.realtime.executor import parse_io
from ehatrack.realtime.rig import RigConfig
from ehatrack.realtime.rigrun import RigRun
from ehatrack.spec.files import save_spec

SPECS = design_all()


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    return save_spec(SPECS["DSMC"], tmp_path_factory.mktemp("spec") / "dsmc.toml")


def _columns(path) -> dict[str, list[float]]:
    """The log's samples (its last row, the final safe write with io 9..14, is not a sample)."""
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if "io" not in r or float(r["io"]) < 9]
    return {name: [float(r[name]) for r in rows] for name in rows[0]}


def _p99(x: list[float]) -> float:
    """The 99th percentile with linear interpolation between order statistics (numpy's default)."""
    s = sorted(x)
    pos = 0.99 * (len(s) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def _us(x: float) -> str:
    return f"{x:.1f}" if x < 1000 else f"{x:.0f}"


def _check_page(chromium, page, n_images=2):
    check = chromium.open(page, width=1280, height=900)
    assert check.errors == []
    assert len(check.images) == n_images and all(i["complete"] and i["width"] > 0 for i in check.images)
    phone = chromium.open(page, width=390, height=844, mobile=True)
    assert phone.errors == [] and phone.scroll_width <= phone.client_width
    return check


def _rows(table) -> dict[str, list[str]]:
    return {r[0]: r[1:] for r in table[1:]}


def _check_timing(table, log, columns):
    rows = _rows(table)
    assert table[0] == ["µs per sample", "min", "median", "p99", "max", "samples"]
    for col, label in columns:
        x = log[col]
        if col == "compute_us" and "fault" in log:  # the controller runs only outside the safe state
            x = [v for v, f in zip(x, log["fault"], strict=True) if f == 0]
        expect = [_us(min(x)), _us(statistics.median(x)), _us(_p99(x)), _us(max(x)), str(len(x))]
        assert rows[label] == expect, label


TIMING = (
    ("lateness_us", "wake-up lateness"),
    ("io_us", "I/O (read + write)"),
    ("compute_us", "compute (controller step)"),
)


def test_run_report_after_a_fault(chromium, spec_file, tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(
        "[safe]\nramp_v_s = 40.0\n[scheduling]\npriority = 0\n[inject]\nglitch_at_s = 1.5\nglitch_mm = 1e300\n"
    )
    out = tmp_path / "out"
    code = main(["run", str(spec_file), "--io", "sim:linear", "--duration", "2", "--rig", str(rig), "--out", str(out),
                 "--json"])  # fmt: skip
    assert code == 3
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert "run DSMC" not in captured.err  # --json: no progress
    assert doc["report"]["html"] == str(out / "run.html")
    for name in ("run.html", "run.md", "run.png", "run_timing.png", "run.json"):
        assert (out / name).stat().st_size > 0, name
    check = _check_page(chromium, out / "run.html")
    assert check.title == "Real-time run: DSMC on sim:linear"
    fault = doc["faults"][0]
    assert fault["cause"] == "range" and fault["sample"] == 300
    row = check.tables["fault-list"][1]  # the loop's own lateness at the fault is a measurement
    assert row[:4] == ["range", "300", "1.500", "1e+300"] and float(row[4]) >= 0 and row[5] == "0"
    log = _columns(out / "rt_log.csv")
    _check_timing(check.tables["timing-stats"], log, TIMING)
    counters = _rows(check.tables["timing-counters"])
    assert counters["overruns (started over one period late)"] == [str(doc["timing"]["overruns"])]
    # tracking: samples before the fault only, against the log
    e = [r - y for k, r, y, f in zip(log["k"], log["r"], log["y"], log["fault"], strict=True) if f == 0 and k < 400]
    rms = math.sqrt(sum(x * x for x in e) / len(e))
    tracking = _rows(check.tables["tracking-metrics"])
    assert tracking["RMSE (mm)"] == [f"{rms:.4f}"] and tracking["samples"] == ["300"]
    settings = _rows(check.tables["settings"])
    assert settings["I/O driver"] == ["sim:linear"] and settings["period"] == ["5 ms"]
    assert settings["scheduling"] == ["normal (SCHED_FIFO not asked for: priority 0)"]
    assert settings["safe command"] == ["0 V, ramped at 40 V/s (within 2 s)"]
    assert settings["spec file"] == ["dsmc.toml"]
    md = (out / "run.md").read_text()
    assert "range" in md and "![" in md and "run_timing.png" in md


def test_run_report_has_the_steady_state_errors(chromium, tmp_path):
    traj = point_to_point([40.0, 60.0], start=30.0, duration=5.0, transition=1.0, ts=0.005)
    session = RigRun(SPECS["LQR"], parse_io("sim:linear"), traj.r, tmp_path, rig=RigConfig(priority=0),
                     hold_windows=traj.hold_windows)  # fmt: skip
    res = session.run()
    assert res.exit_code == 0
    windows = [w for w in traj.hold_windows if w[1] <= traj.r.size * 0.005 + 1e-9]
    assert len(windows) >= 2
    log = _columns(tmp_path / "rt_log.csv")
    table = _check_page(chromium, tmp_path / "run.html").tables["sse"]
    assert len(table) == len(windows) + 1
    for (t0, t1), row in zip(windows, table[1:], strict=True):
        e = [r - y for t, r, y in zip(log["t"], log["r"], log["y"], strict=True) if t0 - 1e-9 <= t < t1 - 1e-9]
        assert row[3] == f"{statistics.fmean(e):.4f}"
        assert row[2] == f"{t0:g} – {t1:g}"
    assert res.doc["metrics"]["sse"] == pytest.approx([float(row[3]) for row in table[1:]], abs=1e-4)
    assert "No fault" in (tmp_path / "run.md").read_text()


def test_scheduling_fallback_is_a_warning(tmp_path, monkeypatch):
    # SCHED_FIFO refused (as for a user without the privilege): the page says so up front
    from ehatrack.realtime import rigrun

    traj = point_to_point([40.0], start=30.0, duration=1.5, transition=0.2, ts=0.005)
    session = RigRun(SPECS["PID"], parse_io("sim:linear"), traj.r, tmp_path, rig=RigConfig(priority=99))
    real_stats = rigrun.CLoop.stats

    def refused(self):
        s = real_stats(self)
        s.sched_fifo, s.sched_note = False, "SCHED_FIFO 99 not permitted (Operation not permitted): normal scheduling"
        return s

    monkeypatch.setattr(rigrun.CLoop, "stats", refused)
    session.run()
    md = (tmp_path / "run.md").read_text()
    assert "> **Note:** Not real-time scheduled: SCHED_FIFO 99 not permitted" in md
    assert "| scheduling | normal (SCHED_FIFO refused) |" in md


def test_realtime_report(chromium, spec_file, tmp_path, capsys):
    out = tmp_path / "rt"
    assert main(["realtime", str(spec_file), "--local", "linear", "--duration", "1.5", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert f"report {out / 'realtime.html'}" in captured.out
    # not a terminal: plain progress lines, the last one at 100 %
    lines = [x for x in captured.err.splitlines() if x.startswith("realtime DSMC on local linear:")]
    assert lines and lines[-1].startswith("realtime DSMC on local linear: 1.5/1.5 s (100 %), ")
    assert "overrun" in lines[-1]
    check = _check_page(chromium, out / "realtime.html")
    log = _columns(out / "realtime_log.csv")
    assert len(log["t"]) == 300
    _check_timing(check.tables["timing-stats"], log, TIMING)
    md = (out / "realtime.md").read_text()
    assert "no fault handling" in md and "prototyping loop" in md
    assert main(["realtime", str(spec_file), "--local", "linear", "--duration", "0.2", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    # unpaced: no lateness row (it is not measured), and the page says why
    fast = tmp_path / "fast"
    assert main(["realtime", str(spec_file), "--local", "linear", "--duration", "1", "--no-pace", "--quiet",
                 "--out", str(fast)]) == 0  # fmt: skip
    md = (fast / "realtime.md").read_text()
    assert "Not paced (--no-pace)" in md and "| wake-up lateness |" not in md and "| compute (controller step) |" in md


def test_run_progress_lines_and_quiet(spec_file, tmp_path, capsys):
    assert main(["run", str(spec_file), "--io", "sim:linear", "--duration", "0.5", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("run DSMC on sim:linear:")]
    assert lines[-1].startswith("run DSMC on sim:linear: 0.5/0.5 s (100 %), ") and " overrun" in lines[-1]
    assert (
        main(["run", str(spec_file), "--io", "sim:linear", "--duration", "0.5", "--out", str(tmp_path), "--quiet"]) == 0
    )
    assert "run DSMC" not in capsys.readouterr().err


def test_progress_bar_on_a_terminal(spec_file, tmp_path, monkeypatch):
    # a terminal gets rich's bar (one line redrawn in place), not the plain lines
    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    assert main(["run", str(spec_file), "--io", "sim:linear", "--duration", "0.5", "--out", str(tmp_path)]) == 0
    text = tty.getvalue()
    assert "\x1b[" in text and "run DSMC on sim:linear" in text and "(100 %)" not in text


def test_figures_draw_a_glitch_on_the_edge(tmp_path):
    # a 1e300 mm reading must not set the position axis: the good readings do
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.realtime import figures

    n = 800
    t = np.arange(n) * 0.005
    r = np.full(n, 40.0)
    y = 40.0 + 0.01 * np.sin(t)
    y[600] = 1e300
    fault = np.where(np.arange(n) >= 600, 2.0, 0.0)
    log = {"k": np.arange(n, dtype=float), "t": t, "r": r, "y": y, "u": np.sin(50 * t), "fault": fault,
           "lateness_us": np.full(n, 20.0), "compute_us": np.full(n, 1.0), "io_us": np.full(n, 5.0)}  # fmt: skip
    seen = {}
    real_save = figures._save

    def keep(fig, path):
        seen[path.name] = [a.get_ylim() for a in fig.axes]
        return real_save(fig, path)

    figures._save, saved = keep, figures._save
    try:
        paths = figures.write_run_figures(
            tmp_path, "g", log, "glitch", 0.005, {"cause": "range", "sample": 600, "time": 3.0}
        )
    finally:
        figures._save = saved
    plt.close("all")
    assert [p.name for p in paths] == ["g.png", "g_timing.png"]
    lo, hi = seen["g.png"][0]
    assert 39.0 < lo < 40.0 < hi < 41.0
    # timing: the period (5000 µs) is on the scale; nothing below zero
    lo, hi = seen["g_timing.png"][0]
    assert lo == 0.0 and hi >= 5000.0
