"""``eharun``, the standalone C real-time program: from ``ehatrack run --export-rt`` and from a compiled-in header."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.report import read_log
from ehatrack.runtime.simulate import simulate
from ehatrack.spec.cheader import spec_to_c_header
from ehatrack.spec.controller_spec import Limits
from ehatrack.spec.files import save_spec
from ehatrack.twin import TwinPlant

ROOT = Path(__file__).resolve().parents[1]
SPEC = design_all()["DSMC"]


def build_eharun(tmp_path, *defines):
    srcs = sorted(str(p) for p in (ROOT / "csrc" / "src").rglob("*.c"))
    exe = tmp_path / "eharun"
    cmd = ["gcc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-I", str(ROOT / "csrc" / "include")]
    cmd += ["-I", str(ROOT / "csrc" / "src"), *defines, *srcs, str(ROOT / "csrc" / "apps" / "eharun.c")]
    subprocess.run([*cmd, "-o", str(exe), "-lm", "-lpthread"], check=True, capture_output=True)
    return exe


@pytest.mark.slow
def test_exported_config_runs_standalone_like_the_batch_runner(tmp_path, capsys):
    spec_file = save_spec(SPEC, tmp_path / "dsmc.toml")
    conf = tmp_path / "run.conf"
    code = main(["run", str(spec_file), "--io", "sim:twin", "--duration", "1", "--export-rt", str(conf)])
    assert code == 0 and conf.exists() and (tmp_path / "run.conf.ref.txt").exists()
    assert "eharun" in capsys.readouterr().out
    exe = build_eharun(tmp_path)
    out = tmp_path / "o"
    out.mkdir()
    proc = subprocess.run([str(exe), str(conf), "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "rt_summary.json").read_text())
    assert summary["faults"] == [] and summary["stop"] == "end" and summary["timing"]["samples"] == 200
    assert summary["safe_command_confirmed"] is True and summary["latency_probe"]["samples"] > 0
    assert "safe command 0 V taken by the in-process plant" in proc.stdout
    log = read_log(out / "rt_log.csv")
    assert log["io"][-1] == 10 and np.isnan(log["y"][-1])  # the final safe write, confirmed
    log = {c: v[:-1] for c, v in log.items()}
    spec = SPEC.with_limits(Limits(y_min=5.0, y_max=295.0))
    batch = simulate(spec, TwinPlant(seed=1), log["r"])
    assert np.array_equal(batch.y, log["y"]) and np.array_equal(batch.u, log["u"])

    # a glitch the config cannot parse, and a missing reference: one line, exit 2
    bad = tmp_path / "bad.conf"
    bad.write_text(conf.read_text().replace("watchdog = 4", "watchdog = four"))
    proc = subprocess.run([str(exe), str(bad), "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2 and "watchdog" in proc.stderr and "not an integer" in proc.stderr
    bad.write_text(conf.read_text().replace("ref = run.conf.ref.txt", "ref = missing.txt"))
    proc = subprocess.run([str(exe), str(bad), "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2 and "missing.txt" in proc.stderr


@pytest.mark.slow
def test_compiled_in_spec_and_an_e_stop(tmp_path, capsys):
    spec = SPEC.with_limits(Limits(y_min=5.0, y_max=295.0))
    header = tmp_path / "dsmc_config.h"
    header.write_text(spec_to_c_header(spec))
    spec_file = save_spec(spec, tmp_path / "dsmc.toml")
    conf = tmp_path / "run.conf"
    assert main(["run", str(spec_file), "--io", "sim:twin", "--duration", "60", "--export-rt", str(conf)]) == 0
    capsys.readouterr()
    controller_keys = set(spec.config_numbers())
    rig_only = [ln for ln in conf.read_text().splitlines() if ln.split(" = ")[0] not in controller_keys]
    conf.write_text("\n".join(rig_only) + "\n")
    exe = build_eharun(tmp_path, f'-DEHA_SPEC_HEADER="{header}"', "-DEHA_SPEC_SYMBOL=EHA_CONFIG_DSMC")
    out = tmp_path / "o"
    out.mkdir()
    proc = subprocess.Popen([str(exe), str(conf), "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        t_end = time.monotonic() + 60
        log_file = out / "rt_log.csv"
        while time.monotonic() < t_end and not (log_file.exists() and log_file.read_text().count("\n") > 200):
            time.sleep(0.1)
        proc.send_signal(signal.SIGUSR1)  # an external e-stop
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 3, err
    summary = json.loads((out / "rt_summary.json").read_text())
    assert summary["faults"][0]["cause"] == "estop" and summary["safe_command"] == 0.0
    assert summary["safe_command_confirmed"] is True
    log = read_log(out / "rt_log.csv")
    assert log["u"][-1] == 0.0 and log["fault"][-1] == 7 and log["io"][-1] == 10
    # the first samples are the batch runner's: the compiled-in spec is the same controller
    batch = simulate(spec, TwinPlant(seed=1), np.loadtxt(tmp_path / "run.conf.ref.txt"))
    k = int(summary["faults"][0]["sample"])
    assert np.array_equal(batch.u[:k], log["u"][:k])
    # the controller's fields cannot be given again when they are compiled in
    conf.write_text(conf.read_text() + "kp = 1.0\n")
    bad = subprocess.run([str(exe), str(conf), "--out", str(out)], capture_output=True, text=True)
    assert bad.returncode == 2 and "compiled in" in bad.stderr


@pytest.fixture(scope="module")
def eharun_udp(tmp_path_factory):
    """(eharun, an exported DSMC configuration's lines for io = udp:..., its folder): 1 s."""
    tmp = tmp_path_factory.mktemp("eharun_udp")
    spec_file = save_spec(SPEC, tmp / "dsmc.toml")
    conf = tmp / "run.conf"
    assert (
        main(["run", str(spec_file), "--io", "sim:twin", "--duration", "1", "--export-rt", str(conf), "--quiet"]) == 0
    )
    lines = [ln for ln in conf.read_text().splitlines() if not ln.startswith(("twin.", "io = "))]
    return build_eharun(tmp), lines, tmp


def _udp_conf(eharun_udp, port: int) -> Path:
    _, lines, tmp = eharun_udp
    conf = tmp / f"udp{port}.conf"
    conf.write_text("\n".join([*lines, f"io = udp:127.0.0.1:{port}"]) + "\n")
    return conf


@pytest.mark.slow
def test_eharun_with_a_key_and_the_desktop_profile_against_the_hil_server(eharun_udp, tmp_path):
    """eharun --key FILE --profile desktop: the session authenticated, the deadlines sized from the
    measured latency and said so, the safe command acknowledged by the server."""
    exe = eharun_udp[0]
    key = tmp_path / "hil.key"
    key.write_bytes(b"0123456789abcdef0123456789abcdef")
    key.chmod(0o600)
    with PlantServer(TwinPlant(seed=1), key=key.read_bytes()) as server:
        conf = _udp_conf(eharun_udp, server.port)
        # without the key the server drops every datagram: the session never opens
        proc = subprocess.run([str(exe), str(conf), "--out", str(tmp_path)], capture_output=True, text=True,
                              timeout=60)  # fmt: skip
        assert proc.returncode == 2 and "eharun:" in proc.stderr, proc.stderr
        assert server.stats["unauthenticated"] >= 1 and server.stats["sessions"] == 0
        out = tmp_path / "o"
        out.mkdir()
        cmd = [str(exe), str(conf), "--out", str(out), "--key", str(key), "--profile", "desktop"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        held = server.command
        stats = server.stats
    summary = json.loads((out / "rt_summary.json").read_text())
    assert proc.returncode == 0, proc.stderr + json.dumps(summary["faults"])
    assert stats["sessions"] == 1 and held == 0.0
    assert summary["profile"] == "desktop" and "desktop profile, for HIL simulation" in summary["profile_note"]
    assert "note: desktop profile" in proc.stdout
    safety = summary["safety"]
    assert safety["stall_limit_ms"] >= 100.0 and safety["watchdog_samples"] >= 20 and safety["read_timeout_ms"] >= 3.0
    assert summary["safe_command_confirmed"] is True and summary["confirmed_by"] == "server ack"
    assert summary["safe_evidence"] == "acknowledged by the HIL server"
    assert "safe command 0 V acknowledged by the HIL server" in proc.stdout
    check = summary["latency_check"]
    assert check["exceeded"] in (True, False) and check["run_p99_us"] == summary["timing"]["lateness_p99_us"]
    assert (check["note"] != "") == check["exceeded"]


@pytest.mark.slow
def test_eharun_refuses_a_bad_profile_or_key_in_one_line(eharun_udp, tmp_path):
    exe, _, tmp = eharun_udp
    conf = _udp_conf(eharun_udp, 9)
    short = tmp_path / "short.key"
    short.write_text("secret\n")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sim = tmp / "run.conf"  # the exported sim:twin one
    for args, fragment in (
        (["--profile", "laptop"], "--profile must be rig or desktop, got laptop"),
        (["--key", str(short)], "--key: " + str(short) + ": a key of 6 bytes; give 16 to 256"),
        (["--key", str(fifo)], "is a named pipe (FIFO), not a key file"),
        (["--key", "/dev/zero"], "/dev/zero: is a character device, not a key file"),
        (["--key", str(tmp_path / "missing.key")], "no such key file"),
    ):
        t0 = time.monotonic()
        proc = subprocess.run([str(exe), str(conf), "--out", str(tmp_path), *args], capture_output=True, text=True,
                              timeout=30)  # fmt: skip
        assert proc.returncode == 2 and time.monotonic() - t0 < 10, (args, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and fragment in lines[0], (args, lines)
    proc = subprocess.run([str(exe), str(sim), "--out", str(tmp_path), "--key", str(short)], capture_output=True,
                          text=True, timeout=30)  # fmt: skip
    assert proc.returncode == 2 and "--key is for a HIL server (io = udp:HOST:PORT), not io = sim:twin" in proc.stderr
    for bad in ("udp:127.0.0.1:70000", "udp:127.0.0.1:", "udp:127.0.0.1:4294972851"):
        c = tmp / "port.conf"  # beside the reference
        c.write_text(conf.read_text().replace("io = udp:127.0.0.1:9", f"io = {bad}"))
        proc = subprocess.run([str(exe), str(c), "--out", str(tmp_path)], capture_output=True, text=True, timeout=30)
        assert proc.returncode == 2 and "io = udp:" in proc.stderr, (bad, proc.stderr)
