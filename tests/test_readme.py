"""README.md against the code: the command-line reference is the parser's, every option has a help
text, every command it shows exists, and its Python snippets run."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ehatrack.cli import build_parser
from ehatrack.cli.reference import BEGIN, END, render, update

README = Path(__file__).resolve().parents[1] / "README.md"


def _actions(parser, path=()):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _actions(sub, (*path, name))
        elif not isinstance(a, argparse._HelpAction):
            yield path, a


def test_cli_reference_is_the_parsers():
    text = README.read_text()
    assert BEGIN in text and END in text
    assert update(text, build_parser()) == text, "README's command-line reference is stale: run `make readme`"


def test_every_option_is_documented():
    missing = [
        f"ehatrack {' '.join(p)} {a.option_strings or a.dest}" for p, a in _actions(build_parser()) if not a.help
    ]
    assert not missing, f"options without a help text (the README is generated from it): {missing}"
    block = README.read_text().split(BEGIN)[1].split(END)[0]
    for path, a in _actions(build_parser()):
        for opt in a.option_strings:
            assert f"`{opt}`" in block, f"ehatrack {' '.join(path)} {opt} is not in the README"


def test_reference_check_fails_when_an_option_is_added():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["reproduce"]
    sub.add_argument("--brand-new", help="an option the README does not have yet")
    assert update(README.read_text(), parser) != README.read_text()
    assert "`--brand-new`" in render(parser)


def test_every_command_shown_exists():
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    text = README.read_text()
    used = set(re.findall(r"`ehatrack ([a-z][a-z-]*)", text)) | set(re.findall(r"^ehatrack ([a-z][a-z-]*)", text, re.M))
    assert used, "the README shows no command"
    assert used <= set(commands), f"README shows commands that do not exist: {sorted(used - set(commands))}"
    for name in commands:
        assert f"`ehatrack {name}" in text, f"ehatrack {name} is missing from the README's overview"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_python_snippets_run(tmp_path):
    blocks = _python_blocks()
    assert len(blocks) >= 3
    code = "\n".join(blocks)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "DSMC on the twin" in done.stdout


@pytest.mark.parametrize("command", ["make demo", "make test", "make readme"])
def test_make_targets_shown_exist(command):
    makefile = (README.parent / "Makefile").read_text()
    assert re.search(rf"^{command.split()[1]}:", makefile, re.M), f"{command} is not a Makefile target"


def test_make_demo_says_how_to_call_ehatrack_afterwards():
    # ehatrack is installed in .venv, which a new shell does not know about
    r = subprocess.run(
        ["make", "-n", "-o", ".venv/.installed", "demo"], cwd=README.parent, capture_output=True, text=True, check=True
    )
    assert ".venv/bin/ehatrack --help" in r.stdout and ". .venv/bin/activate" in r.stdout, r.stdout
    assert "out/report.html" in r.stdout


def test_hil_protocol_documented_as_coded():
    from ehatrack.realtime.loop import MAGIC, PACKET, SIZE, VERSION

    text = README.read_text().split("### Hardware-in-the-loop protocol")[1].split("\n### ")[0]
    assert f"`{PACKET.format}`" in text and f"{PACKET.size}-byte" in text and f"{SIZE}-byte" in text
    v3 = README.read_text().split(f"### HIL protocol v{VERSION}")[1].split("\n## ")[0]
    assert f"`{MAGIC.decode()}`" in v3 and f"version, {VERSION}" in v3 and f"{SIZE}-byte" in v3


def test_twin_params_prints_the_shipped_file(capsys, tmp_path):
    from importlib import resources

    from ehatrack.cli import main

    shipped = (resources.files("ehatrack") / "data" / "twin_default.toml").read_text()
    assert main(["twin", "params"]) == 0
    assert capsys.readouterr().out == shipped
    out = tmp_path / "bench.toml"
    assert main(["twin", "params", "-o", str(out)]) == 0 and out.read_text() == shipped
    assert main(["twin", "params", "-o", str(out)]) == 2  # no silent overwrite
    assert "exists" in capsys.readouterr().err
    assert main(["twin", "check", str(out)]) == 0
