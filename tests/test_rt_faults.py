"""Fault injection: each case ends in the documented behaviour, with the expected valve command.

Network faults go through a loopback UDP proxy between the C loop (``udp``
driver) and the free-running HIL server; it drops, delays, duplicates and
reorders datagrams, only on 127.0.0.1 and bounded in count and time.  Sensor
faults (freeze, glitch) come from the rig file's commissioning ``[inject]``.
Assertions are about behaviour, never latency.
"""

import heapq
import json
import os
import random
import select
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from ehatrack.design.api import design_all
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.realtime.executor import parse_io
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.report import read_log
from ehatrack.realtime.rig import RigConfig
from ehatrack.realtime.rigrun import EXIT_FAULT, EXIT_UNCONFIRMED, RigRun
from ehatrack.twin import TwinPlant

SPECS = design_all()
TRAJ = point_to_point([40.0, 60.0], start=30.0, duration=4.0, transition=1.0, ts=0.005)
# as on a CI machine without privileges; a generous read deadline for a loaded machine
NO_RT = dict(priority=0, lock_memory=False, read_timeout_ms=4.0)
#: where the test is not about the watchdog: ride out a loaded machine's hiccups
PATIENT = dict(NO_RT, watchdog_samples=200)


class Proxy:
    """Loopback UDP proxy for one client and one server.

    Parameters
    ----------
    server_port : int
        The server on 127.0.0.1.
    rule : callable
        ``rule(direction, seq_no, t) -> list of delays (s)``: one entry per copy
        sent (``[]`` drops, ``[0, 0]`` duplicates, ``[0.02]`` delays).
    max_packets, max_time : int, float
        Bounds: the proxy stops by itself after either.
    """

    def __init__(self, server_port, rule, max_packets=50_000, max_time=30.0):
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.connect(("127.0.0.1", server_port))
        self.rule, self.max_packets, self.max_time = rule, max_packets, max_time
        self.client = None
        self.count = {"up": 0, "down": 0, "dropped": 0}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        t0 = time.monotonic()
        pending: list = []
        n = 0
        while not self.stop.is_set() and n < self.max_packets and time.monotonic() - t0 < self.max_time:
            now = time.monotonic()
            while pending and pending[0][0] <= now:
                _, _, sock, data, addr = heapq.heappop(pending)
                (sock.sendto(data, addr) if addr else sock.send(data)) if sock.fileno() >= 0 else None
            wait = max(0.0, min(0.01, pending[0][0] - now)) if pending else 0.01
            ready, _, _ = select.select([self.front, self.back], [], [], wait)
            for sock in ready:
                try:
                    if sock is self.front:
                        data, addr = self.front.recvfrom(128)
                        self.client, direction, out, dest = addr, "up", self.back, None
                    else:
                        data = self.back.recv(128)
                        direction, out, dest = "down", self.front, self.client
                except OSError:
                    continue
                n += 1
                self.count[direction] += 1
                delays = self.rule(direction, self.count[direction], time.monotonic() - t0)
                if not delays:
                    self.count["dropped"] += 1
                for d in delays:
                    heapq.heappush(pending, (time.monotonic() + d, n + random.random(), out, data, dest))

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(timeout=5)
        self.front.close()
        self.back.close()


def run_through(rule, tmp_path, samples=400, rig=None, spec="LQR", owner_timeout=2.0, after=None):
    with PlantServer(TwinPlant(seed=4), owner_timeout=owner_timeout) as server, Proxy(server.port, rule) as proxy:
        rr = RigRun(
            SPECS[spec], parse_io(f"udp:127.0.0.1:{proxy.port}"), TRAJ.r[:samples], tmp_path, rig=rig, probe_s=0.2
        )
        res = rr.run()
        time.sleep(0.05)  # the last datagrams reach the server
        if after:
            after(server)
        return res, server.command, proxy.count


def _log_complete(res):
    k = res.log["k"]  # every sample, then the final safe write
    return np.array_equal(k, np.arange(k.size)) and k.size == res.stats.samples + 1


def test_rare_losses_are_ridden_out(tmp_path):
    rng = random.Random(1)
    res, held, count = run_through(
        lambda d, i, t: [] if rng.random() < 0.01 else [0.0], tmp_path, rig=RigConfig(**PATIENT)
    )
    assert res.exit_code == 0, res.doc["faults"]
    assert res.stats.lost >= 1 and res.stats.predicted == res.stats.lost + res.stats.stale + res.stats.skipped
    assert count["dropped"] >= 1 and held == 0.0 and _log_complete(res)


def test_delayed_packets_are_lost_samples_not_overruns(tmp_path):
    # 10 % of the replies 20 ms late: the loop never waits for them
    rng = random.Random(2)
    rule = lambda d, i, t: [0.02] if d == "down" and rng.random() < 0.1 else [0.0]  # noqa: E731
    res, held, _ = run_through(rule, tmp_path, rig=RigConfig(**PATIENT))
    assert res.exit_code == 0, res.doc["faults"]
    # a loop that waited for each 20 ms reply would overrun ~4 samples per delayed one (3,631 in 4,000
    # before); a loaded machine without real-time priority still costs a few: fewer than the lost ones
    assert res.stats.overruns < max(res.stats.lost + res.stats.stale, 10)
    assert res.stats.lost + res.stats.stale >= 10
    assert held == 0.0


def test_a_blackout_trips_the_watchdog_and_goes_safe(tmp_path):
    # everything lost from t = 0.8 s on: 4 samples are ridden out, the 5th is a fault
    seen = {}

    def after(server):  # the server's own watchdog nulls the valve of its silent owner
        t_end = time.monotonic() + 5.0
        while server.stats["owner_timeouts"] == 0 and time.monotonic() < t_end:
            time.sleep(0.02)
        seen.update(server.stats, command=server.command)

    # a loaded machine without real-time priority may wake the loop 25 ms late before the blackout: a
    # stall fault, acknowledged safe; the blackout is what is tested (the rig file's stall limit, 1 s)
    rig = RigConfig(**NO_RT, watchdog_samples=4, stall_ms=1000.0)
    res, _held, _ = run_through(
        lambda d, i, t: [] if t > 0.8 else [0.0], tmp_path, rig=rig, owner_timeout=0.3, after=after
    )
    # nothing acknowledged the safe command: that comes first, in the exit code and the report
    assert res.exit_code == EXIT_UNCONFIRMED and res.doc["safe_command_confirmed"] is False, res.doc["faults"]
    sc = res.doc["safe_confirmation"]
    assert "no acknowledgement of the safe command" in sc["error"] and sc["confirmed_by"] == ""
    assert res.doc["io_error"] == ""  # the fault's own driver message: none, the link went silent
    assert (tmp_path / "run.md").read_text().startswith("# SAFE STATE NOT CONFIRMED")
    f = res.doc["faults"][0]
    assert f["cause"] in ("watchdog", "stall")
    kf = f["sample"]
    assert res.log["u"][kf] == 0.0  # safe command at the fault sample
    assert np.all(res.log["fault"][:kf] == 0) and _log_complete(res)  # nothing lost before the fault
    assert res.log["io"][-1] == 11  # the final safe write: not confirmed in time
    if f["cause"] == "watchdog":
        assert res.stats.lost + res.stats.stale >= 4 and "the link went silent" in f["origin"]
    assert (tmp_path / "run.json").exists() and (tmp_path / "run.png").exists()
    # the server heard nothing after the blackout: its own watchdog set the valve to the safe command
    assert seen["owner_timeouts"] == 1 and seen["command"] == 0.0


def test_duplicates_and_reordering_never_step_the_plant_twice(tmp_path):
    def rule(direction, i, t):
        if direction == "up" and i % 3 == 0:
            return [0.0, 0.0]  # duplicate every third request
        if direction == "up" and i % 7 == 0:
            return [0.003]  # and let some arrive after later ones
        return [0.0]

    res, held, _ = run_through(rule, tmp_path, rig=RigConfig(**PATIENT))
    assert res.exit_code == 0, res.doc["faults"]
    assert held == 0.0 and _log_complete(res)


@pytest.mark.slow
def test_a_killed_server_ends_the_run_safe(tmp_path):
    port = _free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "ehatrack", "hil", "--port", str(port)], stderr=subprocess.PIPE, text=True
    )
    try:
        assert any("serving" in server.stderr.readline() for _ in range(5))  # after the latency line
        rr = RigRun(
            SPECS["DSMC"], parse_io(f"udp:127.0.0.1:{port}"), TRAJ.r[:800], tmp_path, rig=RigConfig(**PATIENT),
            probe_s=0.2,
        )  # fmt: skip
        killer = threading.Timer(1.7, server.kill)  # the latency probe (0.2 s), then 1.5 s of the run
        killer.start()
        res = rr.run()
        killer.join()
    finally:
        server.kill()
        server.wait()
    assert res.exit_code == EXIT_UNCONFIRMED and not res.doc["safe_command_confirmed"]  # nobody acknowledged it
    f = res.doc["faults"][0]
    assert f["cause"] in ("io", "watchdog") and f["time"] > 1.0
    assert res.log["u"][-1] == 0.0 and _log_complete(res)
    assert np.all(res.log["fault"][: f["sample"]] == 0)


def _sensor_case(tmp_path, **inject):
    rig = RigConfig(**NO_RT, **inject)
    rr = RigRun(SPECS["DSMC"], parse_io("sim:twin"), TRAJ.r[:600], tmp_path, rig=rig)
    return rr.run()


@pytest.mark.parametrize(
    ("inject", "cause"),
    [
        (dict(inject_glitch_at_s=1.0, inject_glitch_mm=1e300), "range"),  # the absurd sample
        (dict(inject_glitch_at_s=1.0, inject_glitch_mm=30.0), "rate"),  # 30 mm in 5 ms: beyond the valve
        (dict(inject_freeze_at_s=0.5), "frozen"),  # stuck while the valve drives the piston up
    ],
)
def test_sensor_faults_latch_with_cause_and_go_safe(tmp_path, inject, cause):
    res = _sensor_case(tmp_path, **inject)
    assert res.exit_code == EXIT_FAULT
    f = res.doc["faults"][0]
    assert f["cause"] == cause
    kf = f["sample"]
    if "inject_glitch_at_s" in inject:
        assert kf == 200
    else:
        assert 100 + 100 <= kf <= 100 + 130  # 0.5 s frozen with the valve open (the ramp from 30 to 40 mm)
    assert res.log["u"][kf] == 0.0 and res.log["k"].size == kf + 2  # the fault sample, then the safe write
    assert np.all(res.log["fault"][:kf] == 0) and res.log["fault"][kf] > 0
    assert res.doc["metrics"]["samples"] == kf  # the tracking numbers stop at the fault


def test_stroke_guard_from_the_spec(tmp_path):
    # a reading 6 mm high at 40 mm is plausible (1.2 m/s) but beyond the spec's guard at 45 mm
    spec = SPECS["PID"].with_limits(SPECS["PID"].limits.__class__(y_min=20.0, y_max=45.0))
    rig = RigConfig(**NO_RT, inject_glitch_at_s=0.5, inject_glitch_mm=6.0)
    res = RigRun(spec, parse_io("sim:linear"), np.full(400, 40.0), tmp_path, rig=rig).run()
    assert res.exit_code == EXIT_FAULT
    f = res.doc["faults"][0]
    assert f["cause"] == "stroke" and f["sample"] == 100 and f["y"] > 45.0
    assert res.log["u"][100] == 0.0 and res.log["k"].size == 102
    assert res.doc["safety"]["stroke_guard"] == [20.0, 45.0]


def test_safe_ramp_on_the_way_out(tmp_path):
    ref = TRAJ.r[:220]  # ends in the middle of a move: the command is not at null
    res = RigRun(SPECS["LQR"], parse_io("sim:twin"), ref, tmp_path, rig=RigConfig(**NO_RT, safe_ramp_v_s=20.0)).run()
    assert res.exit_code == 0
    u = res.log["u"]
    assert u.size > ref.size and u[-1] == 0.0
    assert np.all(np.abs(np.diff(u[ref.size - 1 :])) <= 20.0 * 0.005 + 1e-12)


def _free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("rate", [1e-3, 1e-300])
def test_a_tiny_ramp_ends_within_its_time_limit(tmp_path, rate):
    ref = TRAJ.r[:220]  # ends in the middle of a move: the command is far from null
    rr = RigRun(
        SPECS["LQR"], parse_io("sim:twin"), ref, tmp_path, rig=RigConfig(**NO_RT, safe_ramp_v_s=rate), probe_s=0.2
    )
    res = rr.run()
    assert res.exit_code == 0
    u = res.log["u"]
    assert abs(u[ref.size - 1]) > 0.1 and u[-1] == 0.0  # 100 s at the rate asked for
    ramp = res.doc["safety"]["safe_ramp"]
    assert 1 <= ramp["samples"] <= 2.0 / 0.005 and ramp["ended"] == "sped up to its time limit"
    assert res.log["k"].size - 1 - ref.size <= 400  # at most 2 s of ramp, then the final safe write


def _start(spec_file, out, rig, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "ehatrack", "run", str(spec_file), "--io", "sim:twin", "--out", str(out),
           "--rig", str(rig), "--duration", "60", "--quiet", *extra]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


@pytest.mark.slow
@pytest.mark.parametrize("signals", [1, 2])
def test_signals_are_honoured_during_a_slow_ramp(tmp_path, signals):
    from ehatrack.spec.files import save_spec

    spec_file = save_spec(SPECS["LQR"], tmp_path / "lqr.toml")
    rig = tmp_path / "rig.toml"
    rig.write_text("[safe]\nramp_v_s = 0.1\n[scheduling]\npriority = 0\nlock_memory = false\n")
    out = tmp_path / "run"
    proc = _start(spec_file, out, rig)
    try:
        log = out / "rt_log.csv"
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and not (log.exists() and log.read_text().count("\n") > 300):
            time.sleep(0.05)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)  # the first: the ramp starts (at most 2 s)
        if signals == 2:
            time.sleep(0.2)
            proc.send_signal(signal.SIGTERM)  # the second: straight to null
        _, err = proc.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    doc = json.loads((out / "run.json").read_text())
    ramp = doc["safety"]["safe_ramp"]
    assert doc["safe_command_confirmed"] and read_log(out / "rt_log.csv")["u"][-1] == 0.0
    if signals == 2:
        assert ramp["ended"] == "cut by a second signal" and ramp["samples"] < 400
    else:
        assert ramp["samples"] <= 400
    assert took < 30  # not minutes: the report is written after at most 2 s of ramp
