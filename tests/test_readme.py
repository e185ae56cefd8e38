"""The README and docs/ against the code: the command-line reference (docs/cli.md) is the parser's,
every option has a help text, every command shown exists, every link leads somewhere, the Python
snippets run, and the README stays a page that starts a user (issue 20)."""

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

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CLI_PAGE = ROOT / "docs" / "cli.md"
PAGES = [README, ROOT / "ARCHITECTURE.md", *sorted((ROOT / "docs").glob("*.md"))]


def _actions(parser, path=()):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _actions(sub, (*path, name))
        elif not isinstance(a, argparse._HelpAction):
            yield path, a


def test_cli_reference_is_the_parsers():
    text = CLI_PAGE.read_text()
    assert BEGIN in text and END in text
    assert update(text, build_parser()) == text, "docs/cli.md's command-line reference is stale: run `make docs`"


def test_every_option_is_documented():
    missing = [
        f"ehatrack {' '.join(p)} {a.option_strings or a.dest}" for p, a in _actions(build_parser()) if not a.help
    ]
    assert not missing, f"options without a help text (docs/cli.md is generated from it): {missing}"
    block = CLI_PAGE.read_text().split(BEGIN)[1].split(END)[0]
    for path, a in _actions(build_parser()):
        for opt in a.option_strings:
            assert f"`{opt}`" in block, f"ehatrack {' '.join(path)} {opt} is not in docs/cli.md"


def test_reference_check_fails_when_an_option_is_added():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["reproduce"]
    sub.add_argument("--brand-new", help="an option the page does not have yet")
    assert update(CLI_PAGE.read_text(), parser) != CLI_PAGE.read_text()
    assert "`--brand-new`" in render(parser)


def test_every_command_shown_exists():
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    for page in PAGES:
        text = page.read_text()
        used = set(re.findall(r"`ehatrack ([a-z][a-z-]*)", text)) | set(
            re.findall(r"^ehatrack ([a-z][a-z-]*)", text, re.M)
        )
        assert used <= set(commands), f"{page.name} shows commands that do not exist: {sorted(used - set(commands))}"
    text = README.read_text()
    for name in commands:
        assert f"`ehatrack {name}" in text, f"ehatrack {name} is missing from the README's overview"


def _slug(heading: str) -> str:
    """The anchor GitHub gives a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {_slug(h) for h in re.findall(r"^#+ (.*)$", text, re.M)}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_links_lead_somewhere(page):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue  # https:, mailto:
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{page.name} links to {target}, which does not exist"
        if anchor:
            assert anchor in _anchors(dest), f"{page.name} links to {target}: {dest.name} has no such heading"


def test_the_readme_starts_a_user():
    # issue 20: a page a newcomer reads through, not the manual (that is docs/)
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines: move reference material to docs/"
    long = [i + 1 for i, line in enumerate(lines) if len(line) > 200]
    assert not long, f"README.md lines over 200 characters: {long}"
    text = "\n".join(lines)
    for step in (
        "make demo",
        ".venv/bin/ehatrack",
        "ehatrack design",
        "ehatrack export",
        "--io sim:twin",
        "ehatrack hil",
        "ehatrack identify",
    ):
        assert step in text, f"the README's start lacks {step!r}"


def _python_blocks() -> list[str]:
    """The README's snippet, then docs/python-api.md's, which go on from it."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    return blocks + re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "python-api.md").read_text(), re.S)


def test_python_snippets_run(tmp_path):
    blocks = _python_blocks()
    assert len(blocks) >= 3
    code = "\n".join(blocks)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "DSMC on the twin" in done.stdout


@pytest.mark.parametrize("command", ["make demo", "make test", "make docs"])
def test_make_targets_shown_exist(command):
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(rf"^{command.split()[1]}:", makefile, re.M), f"{command} is not a Makefile target"
    assert any(command in p.read_text() for p in PAGES), f"no page shows {command}"


def test_make_demo_says_how_to_call_ehatrack_afterwards():
    # ehatrack is installed in .venv, which a new shell does not know about
    r = subprocess.run(
        ["make", "-n", "-o", ".venv/.installed", "demo"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert ".venv/bin/ehatrack --help" in r.stdout and ". .venv/bin/activate" in r.stdout, r.stdout
    assert "out/report.html" in r.stdout


def test_hil_protocol_documented_as_coded():
    from ehatrack.realtime.loop import MAGIC, PACKET, SIZE, VERSION

    v3 = (ROOT / "docs" / "realtime.md").read_text().split(f"## HIL protocol v{VERSION}")[1].split("\n## ")[0]
    assert f"`{PACKET.format}`" in v3 and f"{PACKET.size}-byte" in v3 and f"{SIZE}-byte" in v3
    assert f"`{MAGIC.decode()}`" in v3 and f"version, {VERSION}" in v3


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
