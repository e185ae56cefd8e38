"""``eharun``, the standalone C real-time program: from ``ehatrack run --export-rt`` and from a compiled-in header."""

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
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
    assert "safe command 0 V confirmed" in proc.stdout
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
