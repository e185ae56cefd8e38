"""``ehatrack run``: the C real-time loop end to end on loopback and in-process.

Behaviour is asserted, never latency: CI runs on a shared 2-core machine
without real-time privileges.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.realtime.executor import parse_io
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.report import LOG_COLUMNS, read_log
from ehatrack.realtime.rig import RigConfig, rig_from_dict
from ehatrack.realtime.rigrun import RigRun
from ehatrack.runtime.simulate import simulate
from ehatrack.spec.files import save_spec
from ehatrack.twin import TwinPlant

SPECS = design_all()
TRAJ = point_to_point([40.0, 60.0], start=30.0, duration=4.0, transition=1.0, ts=0.005)


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    return save_spec(SPECS["DSMC"], tmp_path_factory.mktemp("spec") / "dsmc.toml")


def test_sim_twin_is_the_batch_run_and_the_json_has_the_interface(spec_file, tmp_path, capsys):
    code = main(["run", str(spec_file), "--io", "sim:twin", "--duration", "1", "--out", str(tmp_path), "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("lateness_p50_us", "lateness_p99_us", "lateness_max_us", "compute_max_us", "overruns"):
        assert key in doc["timing"]
    assert doc["faults"] == [] and doc["stop"] == "end" and doc["safe_command"] == 0.0
    assert set(doc["metrics"]) >= {"rmse", "max_error"}
    assert doc["log"] == str(tmp_path / "rt_log.csv")
    assert (tmp_path / "run.json").exists() and (tmp_path / "run.png").exists()
    log = read_log(doc["log"])
    # 200 samples and the final safe write, confirmed by the in-process plant
    assert tuple(log) == LOG_COLUMNS and log["k"].size == 201
    assert log["k"][-1] == 200 and np.isnan(log["y"][-1]) and log["u"][-1] == 0.0 and log["io"][-1] == 10
    assert doc["safe_command_confirmed"] is True and doc["profile"] == "rig"
    assert doc["latency_probe"]["samples"] > 0 and doc["latency_probe"]["max_us"] >= doc["latency_probe"]["p50_us"]
    log = {c: v[:-1] for c, v in log.items()}
    # same numbers, bit for bit, as the batch runner on the same twin with the run's stroke guard
    spec = SPECS["DSMC"].with_limits(SPECS["DSMC"].limits.__class__(y_min=5.0, y_max=295.0))
    batch = simulate(spec, TwinPlant(seed=1), log["r"])
    assert np.array_equal(batch.y, log["y"]) and np.array_equal(batch.u, log["u"])
    assert doc["metrics"]["rmse"] == pytest.approx(np.sqrt(np.mean((batch.r - batch.y) ** 2)))
    assert any("no stroke guard" in n for n in doc["notes"])


def test_free_running_hil_over_udp(tmp_path):
    spec = SPECS["LQR"]
    with PlantServer(TwinPlant(seed=2)) as server:
        rig = RigConfig(watchdog_samples=200, read_timeout_ms=4.0)  # a loaded CI machine: not what is tested
        res = RigRun(spec, parse_io(f"udp:127.0.0.1:{server.port}"), TRAJ.r[:300], tmp_path, rig=rig).run()
        held = server.command
    assert res.exit_code == 0, res.doc
    assert res.stats.samples == 300 and res.doc["faults"] == []
    assert held == 0.0  # the end of the run left the valve at its safe command
    assert res.doc["safe_command_confirmed"] and res.doc["safe_confirmation"]["status"].startswith(
        "safe write, accepted"
    )
    assert res.doc["safe_confirmation"]["confirmed_by"] == "server ack"
    batch = simulate(spec.with_limits(spec.limits.__class__(y_min=5.0, y_max=295.0)), TwinPlant(seed=2), TRAJ.r[:300])
    rmse_batch = np.sqrt(np.mean((batch.r - batch.y) ** 2))
    assert res.doc["metrics"]["rmse"] < 3 * rmse_batch + 0.1  # a real clock, not the same numbers


def test_bad_input_is_one_line_and_exit_2(spec_file, tmp_path, capsys):
    free = _free_port()
    cases = [
        (["--io", "udp:127.0.0.1:99999"], "1..65535"),
        (["--io", "udp:nohost"], "udp:HOST:PORT"),
        (["--io", "serial:/dev/ttyS0"], "--io must be one of"),
        (["--io", "sim:twin", "--duration", "1000"], "beyond the reference"),
        (["--io", f"udp:127.0.0.1:{free}", "--duration", "1"], "udp:127.0.0.1"),
        (["--io", "udp:no-such-host.invalid:5555", "--duration", "1"], "resolve"),
        (["--io", "comedi:/dev/comedi_not_here", "--duration", "1"], "stroke"),
    ]
    for extra, message in cases:
        code = main(["run", str(spec_file), *extra, "--out", str(tmp_path / "o"), "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert code == 2 and message in err and err.startswith("ehatrack: error:"), (extra, err)
    # --out is checked before the first sample; and from a shell: one line, no traceback
    blocker = tmp_path / "file"
    blocker.write_text("")
    p = subprocess.run(
        [sys.executable, "-m", "ehatrack", "run", str(spec_file), "--io", "sim:twin", "--out", str(blocker / "sub")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "--out" in p.stderr and "Traceback" not in p.stderr


def test_rig_keys_are_the_c_declaration():
    # The rig file's [comedi] keys and the C loop's settings come from the library's one declaration
    # (eha/rt/config.h, io_comedi.h); the ctypes mirrors are generated from it and checked there.
    from ehatrack.realtime import rig, rtlib

    schema = rig.rig_schema()
    c_keys = {f.file_key for f in rtlib.rt_config_fields() + rtlib.comedi_config_fields() if f.file_key}
    file_keys = {f"{t.name}.{k}" for t in schema.tables for k in t.by_name}
    assert c_keys <= file_keys
    assert {k for k in file_keys if k.startswith("comedi.")} == {k for k in c_keys if k.startswith("comedi.")}
    assert {f.name for f in rtlib.comedi_config_fields()} == {n for n, _ in rtlib.comedi_config_type()._fields_}


def test_rig_file_is_validated(tmp_path):
    with pytest.raises(EhatrackError, match="unknown table"):
        rig_from_dict({"plnt": {}})
    with pytest.raises(EhatrackError, match=r"unknown key \[watchdog\] sample \(did you mean \[watchdog\] samples\?\)"):
        rig_from_dict({"watchdog": {"sample": 3}})
    with pytest.raises(EhatrackError, match=r"\[watchdog\] samples must be an integer"):
        rig_from_dict({"watchdog": {"samples": 2.5}})
    with pytest.raises(EhatrackError, match=r"0 <= x <= 99"):
        RigConfig(priority=120)
    with pytest.raises(EhatrackError, match="below the sample time"):
        RigRun(SPECS["PID"], parse_io("sim:twin"), TRAJ.r[:10], tmp_path, rig=RigConfig(read_timeout_ms=6.0))
    with pytest.raises(EhatrackError, match="outside the stroke guard"):
        RigRun(SPECS["PID"], parse_io("sim:twin"), np.full(10, 2.0), tmp_path)
    with pytest.raises(EhatrackError, match="command range"):
        RigRun(SPECS["PID"], parse_io("sim:twin"), TRAJ.r[:10], tmp_path, rig=RigConfig(safe_command_v=12.0))
    rig = tmp_path / "rig.toml"
    rig.write_text("[plant]\nstroke_mm = 200.0\n[safe]\nramp_v_s = 20.0\n[scheduling]\npriority = 0\n")
    r = RigRun(SPECS["PID"], parse_io("sim:linear"), TRAJ.r[:10], tmp_path, rig=__import__(
        "ehatrack.realtime.rig", fromlist=["load_rig"]).load_rig(rig))  # fmt: skip
    assert r.guard == (5.0, 195.0) and r.stroke_source == "the rig file"


def _free_port():
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _start_run(spec_file, out, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "ehatrack", "run", str(spec_file), "--io", "sim:twin", "--out", str(out), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_rows(path, rows, timeout=60.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if path.exists() and path.read_text().count("\n") > rows:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} did not reach {rows} rows")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_safe_with_log_and_report(spec_file, tmp_path, sig):
    proc = _start_run(spec_file, tmp_path, "--duration", "60")
    try:
        _wait_rows(tmp_path / "rt_log.csv", 100)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + sig, err
    doc = json.loads((tmp_path / "run.json").read_text())
    assert doc["stop"] == "request" and doc["signal"] == signal.Signals(sig).name
    log = read_log(tmp_path / "rt_log.csv")
    assert log["u"][-1] == 0.0 and log["k"].size == doc["samples_run"] + 1  # and the final safe write
    assert np.array_equal(log["k"], np.arange(log["k"].size))  # nothing lost from the log
    assert "safe command written" in err
    name = signal.Signals(sig).name
    md = (tmp_path / "run.md").read_text()
    assert f"> **Note:** Stopped by {name} after {doc['samples_run']} of {doc['samples']} samples" in md
    assert f"| ended by | a stop request ({name}) |" in md


@pytest.mark.slow
def test_sigkill_loses_at_most_the_last_second_of_log(spec_file, tmp_path):
    proc = _start_run(spec_file, tmp_path, "--duration", "60", "--quiet")
    try:
        _wait_rows(tmp_path / "rt_log.csv", 400)  # 2 s of samples streamed
        time.sleep(1.5)
        t_kill = time.monotonic()
        proc.kill()
        proc.wait(timeout=30)
    finally:
        proc.kill()
    rows = (tmp_path / "rt_log.csv").read_text().splitlines()
    assert rows[0].split(",") == list(LOG_COLUMNS)
    last = rows[-1] if rows[-1].count(",") == len(LOG_COLUMNS) - 1 else rows[-2]
    k_last = int(last.split(",")[0])
    # the loop ran for at least 2 s + 1.5 s; the writer flushes every 0.2 s
    assert k_last >= 400 + 100
    assert time.monotonic() - t_kill < 30
