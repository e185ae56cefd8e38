"""The command line never shows a traceback: bad input is one line and exit 2, a bug one line and exit 1."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ehatrack import cli
from ehatrack.cli import main


def run_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ehatrack", *map(str, args)], capture_output=True, text=True, env=env)


def _boom(args):
    raise RuntimeError("something the code did not expect")


@pytest.fixture
def broken_export(monkeypatch):
    import ehatrack.cli.export as export

    monkeypatch.setattr(export, "run", _boom)
    real = export.register

    def register(sub):
        real(sub)
        sub.choices["export"].set_defaults(func=_boom)

    monkeypatch.setattr(export, "register", register)


def test_an_unexpected_error_is_one_line_that_says_where_to_report_it(broken_export, capsys, tmp_path):
    assert main(["export", "x.toml", "-o", str(tmp_path / "x.h")]) == cli.EXIT_BUG
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error: RuntimeError: something the code did not expect" in err
    assert "in ehatrack.cli.test" not in err and cli.REPORT_TO in err and "--debug" in err


@pytest.mark.parametrize("where", ["front", "back"])
def test_debug_anywhere_adds_the_traceback(broken_export, capsys, tmp_path, where):
    args = ["export", "x.toml", "-o", str(tmp_path / "x.h")]
    args = ["--debug", *args] if where == "front" else [*args, "--debug"]
    assert main(args) == cli.EXIT_BUG
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "RuntimeError" in err
    assert err.strip().splitlines()[-1].startswith("ehatrack: internal error")


def test_bad_input_with_debug_shows_where_it_was_refused(capsys, tmp_path):
    assert main(["--debug", "export", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "x.h")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1] == (
        f"ehatrack: error: no such spec file: {tmp_path / 'missing.toml'}"
    )


def test_no_traceback_in_a_real_process(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = 1.0\nswiching = "sign"\n')
    proc = run_cli("export", spec, "-o", tmp_path / "s.h")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr == "ehatrack: error: s.toml: unknown key pid.swiching (valid keys: kp, ki, kd, alpha)\n"


def test_help_does_not_load_numpy():
    code = "import sys; from ehatrack.cli import build_parser; build_parser(); print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_schema_command_prints_every_key(capsys):
    assert main(["schema", "spec"]) == 0
    out = capsys.readouterr().out
    for key in ("`switching`", "`u_max`", "`preview`", "`[feedforward]`"):
        assert key in out
    assert main(["schema", "spec", "--json"]) == 0
    import json

    js = json.loads(capsys.readouterr().out)
    assert js["properties"]["law"]["additionalProperties"] is False
