"""The C loop's HIL client against servers that lie and peers that spoof, and the way out of a stalled run.

* a fake server (Python, protocol v3 on loopback) answers in one wrong way per case: every reply is
  checked (token, status, finite and monotonic time stamps, seq, version, value), and a wrong one
  is a fault with its cause, or at least a watchdog fault;
* a spoofer with a raw socket on loopback (root or CAP_NET_RAW; skipped otherwise) sends datagrams
  with the client's address and port, bounded in count and time: it cannot write, close or reset;
* a stalled client (SIGSTOP past the server's owner timeout): the server nulls the valve, and the
  run's JSON says the safe command was confirmed (held by the server's own watchdog).

Behaviour only, never latency.
"""

import json
import math
import os
import random
import signal
import socket
import struct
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
from ehatrack.realtime.loop import (
    BAD_VALUE,
    OK,
    OPEN,
    READ,
    REPLY,
    SAFE,
    WRITE,
    decode,
    encode,
)
from ehatrack.realtime.report import read_log
from ehatrack.realtime.rig import RigConfig
from ehatrack.realtime.rigrun import EXIT_FAULT, RigRun
from ehatrack.spec.files import save_spec
from ehatrack.twin import TwinPlant

SPECS = design_all()
TRAJ = point_to_point([40.0, 60.0], start=30.0, duration=4.0, transition=1.0, ts=0.005)
#: a loaded CI machine's hiccups are not what these tests are about
PATIENT = dict(priority=0, lock_memory=False, read_timeout_ms=4.0, watchdog_samples=100)


class FakeServer:
    """A protocol v3 server on loopback that answers READs wrongly from sample ``bad_from`` on.

    ``mode``: ``token`` (another session's token), ``bad_value`` / ``status99`` (a refusing status),
    ``backwards`` / ``nan_time`` (time stamps), ``version`` (a v2 datagram), ``seq`` (another seq),
    ``silence``, ``nan_value`` / ``huge_value`` (the position), ``jump`` (50 mm in one sample).
    SAFE is always acknowledged, so each case tests the reply checks alone.  Bounded in time.
    """

    def __init__(self, mode, bad_from=40, y0=30.0, max_time=30.0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mode, self.bad_from, self.y, self.max_time = mode, bad_from, y0, max_time
        self.token = random.getrandbits(63) + 1
        self.reads = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _reply(self, addr, kind, seq, value, status=OK, sample=0, t=0.0, token=None):
        data = encode(kind | REPLY, self.token if token is None else token, seq, value, status, sample, t)
        if self.mode == "version" and kind == READ and self.reads > self.bad_from:
            data = b"EHA2" + struct.pack("<H", 2) + data[6:]
        self.sock.sendto(data, addr)

    def _run(self):
        t0 = time.monotonic()
        while not self.stop.is_set() and time.monotonic() - t0 < self.max_time:
            try:
                data, addr = self.sock.recvfrom(128)
            except TimeoutError:
                continue
            msg = decode(data)
            if msg is None:
                continue
            kind, _token, _status, seq, _sample, value, _t = msg
            if kind == OPEN:
                self._reply(addr, OPEN, seq, self.y)
            elif kind == SAFE:
                self._reply(addr, SAFE, seq, value)
            elif kind == READ:
                self.reads += 1
                k, bad = self.reads, self.reads > self.bad_from
                sample, t, y, status, token = k, k * 0.005, self.y, OK, None
                if bad:
                    m = self.mode
                    if m == "silence":
                        continue
                    token = self.token + 1 if m == "token" else None
                    status = {"bad_value": BAD_VALUE, "status99": 99}.get(m, OK)
                    t = {"backwards": (k - 20) * 0.005, "nan_time": math.nan}.get(m, t)
                    y = {"nan_value": math.nan, "huge_value": 1e300, "jump": self.y + 50.0}.get(m, y)
                    seq = seq + 7 if m == "seq" else seq
                self._reply(addr, READ, seq, y, status, sample, t, token)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(timeout=5)
        self.sock.close()


@pytest.mark.parametrize(
    ("mode", "cause", "message"),
    [
        # new in v3: each of these was accepted before, with no fault and no counter
        ("token", "io", "another session's token"),
        ("bad_value", "io", "refused READ: bad value"),
        ("status99", "io", "unknown (status 99)"),
        ("backwards", "io", "time stamp ran backwards"),
        ("nan_time", "io", "non-finite time stamp"),
        # held before, and kept
        ("version", "watchdog", ""),
        ("seq", "watchdog", ""),
        ("silence", "watchdog", ""),
        ("nan_value", "range", ""),
        ("huge_value", "range", ""),
        ("jump", "rate", ""),
    ],
)
def test_every_reply_is_checked(tmp_path, mode, cause, message):
    rig = RigConfig(**dict(PATIENT, watchdog_samples=4))
    with FakeServer(mode) as fake:
        rr = RigRun(SPECS["PID"], parse_io(f"udp:127.0.0.1:{fake.port}"), np.full(2000, 30.0), tmp_path, rig=rig,
                    probe_s=0.2)  # fmt: skip
        res = rr.run()
    assert res.exit_code == EXIT_FAULT, res.doc["faults"]
    f = res.doc["faults"][0]
    assert f["cause"] in (cause, "stall"), f  # a stalled loop on a loaded machine is named as such
    if f["cause"] == cause:
        assert f["sample"] >= 30 and message in res.doc["io_error"], res.doc["io_error"]
    assert res.doc["safe_command_confirmed"] is True  # the fake acknowledges SAFE: the checks alone fail


# --- a spoofer with a raw socket -----------------------------------------------------------------------


def _raw_socket():
    try:
        return socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_UDP)
    except PermissionError:
        pytest.skip("a raw socket needs root or CAP_NET_RAW: the spoofer cannot run here")


def _client_port(server_port: int) -> int | None:
    """The local port of the UDP socket connected to 127.0.0.1:server_port (from /proc/net/udp)."""
    with open("/proc/net/udp") as f:
        for line in f.readlines()[1:]:
            local, remote = line.split()[1:3]
            if int(remote.split(":")[1], 16) == server_port and local.startswith("0100007F"):
                return int(local.split(":")[1], 16)
    return None


def _spoof(raw, src_port, dst_port, payload):
    """One UDP datagram from 127.0.0.1:src_port (the kernel writes the IP header; checksum 0: none)."""
    raw.sendto(struct.pack("!HHHH", src_port, dst_port, 8 + len(payload), 0) + payload, ("127.0.0.1", 0))


def test_a_raw_socket_spoofer_cannot_write_close_or_reset(tmp_path):
    raw = _raw_socket()
    ref = TRAJ.r[:600]
    with PlantServer(TwinPlant(seed=6)) as server:
        rr = RigRun(SPECS["LQR"], parse_io(f"udp:127.0.0.1:{server.port}"), ref, tmp_path, rig=RigConfig(**PATIENT),
                    probe_s=0.2)  # fmt: skip
        sent = {"n": 0}

        def spoofer():
            t_end = time.monotonic() + 10.0
            port = None
            while port is None and time.monotonic() < t_end:
                port = _client_port(server.port)
                time.sleep(0.01)
            if port is None:
                return
            rng = random.Random(3)
            # the issue's attack: seq 2^63 at 10 V, CLOSE, RESET to 290 mm, OPEN; v2's session ids were 1, 2, 3 ...
            for i in range(400):  # bounded in count (400) and time (~1 s)
                guess = i % 40 + 1 if i < 200 else rng.getrandbits(64)
                for data in (
                    encode(WRITE, guess, 2**63, 10.0),
                    encode(4, guess, 2**62, 290.0),  # RESET
                    encode(5, guess, 2**61),  # CLOSE
                    encode(OPEN, 0, rng.getrandbits(64), 290.0),
                ):
                    _spoof(raw, port, server.port, data)
                    sent["n"] += 1
                time.sleep(0.0025)

        th = threading.Thread(target=spoofer, daemon=True)
        th.start()
        res = rr.run()
        th.join(timeout=15)
        time.sleep(0.05)
        stats, held = server.stats, server.command
    raw.close()
    assert sent["n"] == 1600
    assert res.exit_code == 0, res.doc["faults"]
    assert res.doc["safe_command_confirmed"] and held == 0.0
    log = read_log(tmp_path / "rt_log.csv")
    y = log["y"][:-1]
    assert np.nanmax(np.abs(np.diff(y))) < 5.0 and np.nanmax(y) < 70.0  # never reset to 290 mm, never pinned
    assert stats["sessions"] == 1 and stats["resets"] == 1  # one OPEN: the client's
    assert stats["forged"] > 0  # seen, counted and dropped


# --- a stalled client ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_stalled_client_leaves_the_valve_at_the_safe_command(tmp_path):
    spec_file = save_spec(SPECS["LQR"], tmp_path / "lqr.toml")
    out = tmp_path / "run"
    with PlantServer(TwinPlant(seed=7), owner_timeout=1.0) as server:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        cmd = [sys.executable, "-m", "ehatrack", "run", str(spec_file), "--io", f"udp:127.0.0.1:{server.port}",
               "--duration", "60", "--out", str(out), "--quiet"]  # fmt: skip
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            t_end = time.monotonic() + 60
            log = out / "rt_log.csv"
            while time.monotonic() < t_end and not (log.exists() and log.read_text().count("\n") > 300):
                time.sleep(0.05)
            moving = server.command
            proc.send_signal(signal.SIGSTOP)  # a swapping or overloaded PC does this
            t_end = time.monotonic() + 10
            while server.stats["owner_timeouts"] == 0 and time.monotonic() < t_end:
                time.sleep(0.02)
            nulled, stats = server.command, server.stats
            time.sleep(0.3)
            proc.send_signal(signal.SIGCONT)
            _, err = proc.communicate(timeout=60)
        finally:
            proc.kill()
        held = server.command
    assert stats["owner_timeouts"] == 1 and nulled == 0.0 and held == 0.0, (moving, nulled, held)
    doc = json.loads((out / "run.json").read_text())
    assert proc.returncode == EXIT_FAULT, err
    f = doc["faults"][0]
    # the loop woke more than a second late: its own stall, said so (or the session the server ended)
    assert f["cause"] in ("stall", "io"), f
    if f["cause"] == "stall":
        assert f["lateness_ms"] > 1000.0 and "stalled" in f["origin"]
    assert doc["safe_command_confirmed"] is True
    assert doc["safe_confirmation"]["status"] == "safe write, held by the plant side's own watchdog"
    rows = read_log(out / "rt_log.csv")
    assert rows["io"][-1] == 14 and rows["u"][-1] == 0.0  # the final safe write is the log's last row
    assert doc["safe_confirmation"]["confirmed_by"] == "server watchdog"
    assert "safe command 0 V held by the HIL server's own watchdog" in err


# --- the key file, and the profiles ----------------------------------------------------------------------


def test_key_files_are_checked(tmp_path):
    """The C library's key rules (eha_key_read), for ehatrack hil, ehatrack run and eharun alike."""
    from ehatrack.errors import EhatrackError
    from ehatrack.realtime.key import is_loopback, load_key

    good = tmp_path / "hil.key"
    good.write_bytes(b"0123456789abcdef0123456789abcdef\n")
    good.chmod(0o600)
    said = []
    assert load_key(good, warn=said.append) == b"0123456789abcdef0123456789abcdef"  # one newline dropped
    assert said == []
    crlf = tmp_path / "crlf.key"
    crlf.write_bytes(b"0123456789abcdef\r\n")
    crlf.chmod(0o644)  # readable by others: read, with a warning
    assert load_key(crlf, warn=said.append) == b"0123456789abcdef"
    assert len(said) == 1 and "other users may read it (mode 644)" in said[0] and "chmod 600" in said[0]
    for name, data, message in (
        ("short.key", b"secret\n", "a key of 6 bytes; give 16 to 256"),
        ("empty.key", b"", "a key of 0 bytes"),
        ("newline.key", b"\n", "a key of 0 bytes"),
        ("huge.key", b"k" * 10_000_000, "larger than 258 bytes: not a key file"),  # not "a key of 258 bytes"
    ):
        f = tmp_path / name
        f.write_bytes(data)
        with pytest.raises(EhatrackError, match=message):
            load_key(f)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(EhatrackError, match=r"fifo: is a named pipe \(FIFO\), not a key file"):
        load_key(fifo)
    assert time.monotonic() - t0 < 1.0
    with pytest.raises(EhatrackError, match="/dev/zero: is a character device, not a key file"):
        load_key("/dev/zero")
    with pytest.raises(EhatrackError, match="not a key file"):
        load_key(tmp_path)  # a folder
    with pytest.raises(EhatrackError, match="--key: no such key file"):
        load_key(tmp_path / "missing.key")
    assert is_loopback("127.0.0.1") and is_loopback("127.3.2.1") and is_loopback("localhost")
    assert not is_loopback("10.0.0.1") and not is_loopback("no-such-host.invalid") and not is_loopback("")


def test_hil_warns_without_a_key_beyond_loopback(capsys):
    from ehatrack.cli import main

    # 0.0.0.0 binds every interface of this machine: beyond loopback (nothing is sent anywhere)
    assert main(["hil", "--host", "0.0.0.0", "--port", "0", "--duration", "0.3"]) == 0
    err = capsys.readouterr().err
    assert "without --key" in err and "wake-up latency" in err and "serving" in err


def test_desktop_settings_are_sized_from_the_measured_latency():
    from ehatrack.realtime.executor import LatencyProbe
    from ehatrack.realtime.rigrun import desktop_settings

    quiet = LatencyProbe(1.0, 1000.0, 1000, 60.0, 200.0, 900.0, True, True)
    loaded = LatencyProbe(1.0, 1000.0, 1000, 110.0, 660.0, 60_000.0, False, False)
    q = desktop_settings(quiet, 0.005, 0.002, 4)
    assert q == {"read_timeout": pytest.approx(0.003), "watchdog": 20, "stall_limit": 0.1}  # the floors
    d = desktop_settings(loaded, 0.005, 0.002, 4)
    assert d["stall_limit"] == pytest.approx(0.6) and d["watchdog"] == 120
    assert d["read_timeout"] == pytest.approx(0.003)  # 0.6 Ts above 3 x 660 us + 0.5 ms
    slow = desktop_settings(LatencyProbe(1.0, 1000.0, 1000, 110.0, 1100.0, 9e3, False, False), 0.005, 0.002, 4)
    assert slow["read_timeout"] == pytest.approx(3 * 1100e-6 + 5e-4)
    worst = desktop_settings(LatencyProbe(1.0, 1000.0, 1000, 1e3, 1e4, 1e6, False, False), 0.005, 0.002, 4)
    assert worst["stall_limit"] == 1.0 and worst["read_timeout"] == pytest.approx(0.004)  # capped


def test_the_rig_profile_names_the_latency_and_the_deadline_it_breaks(tmp_path, monkeypatch):
    from ehatrack.realtime import rigrun
    from ehatrack.realtime.executor import LatencyProbe

    loaded = LatencyProbe(1.0, 1000.0, 1000, 110.0, 2400.0, 60_000.0, True, True)
    monkeypatch.setattr(rigrun, "probe_latency", lambda *a: loaded)
    rr = RigRun(SPECS["PID"], parse_io("udp:127.0.0.1:9"), TRAJ.r[:10], tmp_path)
    rr.measure()
    warning = [n for n in rr.notes if n.startswith("warning:")]
    assert warning and "max 60.00 ms" in warning[0] and "stall limit of 25 ms (watchdog 4 samples" in warning[0]
    assert "read deadline of 2 ms" in warning[0] and "--profile desktop" in warning[0]
    rr = RigRun(SPECS["PID"], parse_io("udp:127.0.0.1:9"), TRAJ.r[:10], tmp_path, profile="desktop")
    rr.measure()
    assert rr.config["stall_limit"] == pytest.approx(0.6) and rr.config["watchdog"] == 120
    assert "desktop profile, for HIL simulation on an ordinary PC" in rr.profile_note


def test_a_desktop_hil_run_says_so_everywhere(tmp_path, capsys):
    from ehatrack.cli import main

    spec_file = save_spec(SPECS["LQR"], tmp_path / "lqr.toml")
    with PlantServer(TwinPlant(seed=2)) as server:
        code = main(["run", str(spec_file), "--io", f"udp:127.0.0.1:{server.port}", "--profile", "desktop",
                     "--duration", "1.5", "--out", str(tmp_path / "o"), "--json"])  # fmt: skip
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert code == 0, doc["faults"]
    assert doc["profile"] == "desktop" and "desktop profile" in doc["profile_note"]
    assert doc["latency_probe"]["samples"] >= 900 and doc["safe_command_confirmed"] is True
    assert "desktop profile" in captured.err
    md = (tmp_path / "o" / "run.md").read_text()
    assert "[desktop profile]" in md and "Desktop profile:" in md
