"""``eharun`` checks its configuration with the C library's one declaration of the loop's settings.

Each case of ``tests/corpus/eharun.toml`` is a change to a configuration that
``ehatrack run --export-rt`` writes; eharun must refuse it with exit 2 and one
line naming the problem (before the change: accepted, wrapped or hung).
"""

from __future__ import annotations

import json
import os
import subprocess
import tomllib
from pathlib import Path

import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.spec.files import save_spec
from test_rt_standalone import build_eharun

CASES = tomllib.loads((Path(__file__).parent / "corpus" / "eharun.toml").read_text())


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(eharun, a valid configuration's text, its folder) for the DSMC spec on sim:twin, 0.2 s."""
    tmp = tmp_path_factory.mktemp("eharun")
    spec_file = save_spec(design_all()["DSMC"], tmp / "dsmc.toml")
    conf = tmp / "run.conf"
    assert main(["run", str(spec_file), "--io", "sim:twin", "--duration", "0.2", "--export-rt", str(conf)]) == 0
    return build_eharun(tmp), conf.read_text(), tmp


def _changed(text: str, case: dict) -> str:
    lines = text.splitlines()
    for key, value in case.get("set", {}).items():
        at = [i for i, ln in enumerate(lines) if ln.split(" = ", 1)[0] == key]
        assert len(at) == 1, key
        lines[at[0]] = f"{key} = {value}"
    if "drop" in case:
        lines = [ln for ln in lines if ln.split(" = ", 1)[0] != case["drop"]]
    if "append" in case:
        lines.append(case["append"] * case.get("repeat", 1))
    return "\n".join(lines) + "\n"


def _run(exe, conf, out, timeout=30):
    return subprocess.run([str(exe), str(conf), "--out", str(out)], capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_eharun_refuses_it_in_one_line(name, exported, tmp_path, capsys):
    exe, text, folder = exported
    case = CASES[name]
    conf = tmp_path / "bad.conf"
    if "ref" in case:
        (tmp_path / "bad.ref.txt").write_text(case["ref"])
        case = {**case, "set": {"ref": "bad.ref.txt"}}
    else:
        (tmp_path / "run.conf.ref.txt").write_text((folder / "run.conf.ref.txt").read_text())
    conf.write_text(_changed(text, case))
    proc = _run(exe, case.get("config", conf), tmp_path)  # a hang is the timeout's failure
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("eharun: ") and case["fragment"] in lines[0], lines[0]


@pytest.mark.slow
def test_fifos_and_devices_are_refused_at_once(exported, tmp_path):
    exe, text, _ = exported
    fifo = tmp_path / "fifo.conf"
    os.mkfifo(fifo)
    proc = _run(exe, fifo, tmp_path, timeout=10)
    assert proc.returncode == 2 and "is a named pipe (FIFO), not a config file" in proc.stderr
    os.mkfifo(tmp_path / "ref.fifo")
    conf = tmp_path / "c.conf"
    conf.write_text(_changed(text, {"set": {"ref": "ref.fifo"}}))
    proc = _run(exe, conf, tmp_path, timeout=10)
    assert proc.returncode == 2 and "ref.fifo: is a named pipe (FIFO), not a reference file" in proc.stderr


@pytest.mark.slow
def test_what_it_writes_into_json_is_escaped_and_an_opt_in_warns(exported, tmp_path):
    exe, text, folder = exported
    out = tmp_path / 'o"ut\\dir'
    out.mkdir()
    conf = tmp_path / "run.conf"
    (tmp_path / "run.conf.ref.txt").write_text((folder / "run.conf.ref.txt").read_text())
    conf.write_text(_changed(text, {"set": {"u_safe": "-1.0", "safe_open": "1"}}))
    proc = _run(exe, conf, out)
    assert proc.returncode == 0, proc.stderr
    assert "warning: the safe command u_safe = -1 V is outside the valve's null band +-0.2 V" in proc.stderr
    summary = json.loads((out / "rt_summary.json").read_text())  # it was invalid JSON
    assert summary["log"] == str(out / "rt_log.csv") and summary["safe_command"] == -1.0


def test_a_line_break_in_the_io_cannot_become_a_config_line(tmp_path, capsys):
    spec_file = save_spec(design_all()["PID"], tmp_path / "pid.toml")
    rig = tmp_path / "rig.toml"
    rig.write_text("[plant]\nstroke_mm = 300.0\n")
    conf = tmp_path / "run.conf"
    io = "comedi:/dev/comedi0\nwatchdog = 1000"
    code = main(["run", str(spec_file), "--io", io, "--rig", str(rig), "--duration", "0.2", "--export-rt", str(conf)])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("ehatrack: ")]
    assert code == 2 and len(err) == 1 and "line break" in err[0], err
    assert not conf.exists()
