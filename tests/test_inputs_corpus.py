"""The regression corpus of bad inputs (tests/corpus): each file refused by its loader and at the CLI.

``tests/corpus/expected.toml`` maps every file to a fragment of the one-line
message it must give.  ``tests/corpus/campaign.py`` is the larger campaign
(thousands of generated inputs through the command line) whose counts the
issue's closing note reports.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from ehatrack.cli import main
from ehatrack.errors import EhatrackError

CORPUS = Path(__file__).resolve().parent / "corpus"
EXPECTED = tomllib.loads((CORPUS / "expected.toml").read_text())


def _load(kind: str, path: Path):
    if kind == "spec":
        from ehatrack.spec.files import load_spec

        return load_spec(path)
    if kind == "config":
        from ehatrack.experiment.config import load_config

        return load_config(path)
    if kind == "twin":
        from ehatrack.twin.params import load_params

        return load_params(path)
    if kind == "model":
        from ehatrack.ident.modelio import load_model

        return load_model(path)
    if kind == "campaign":
        from ehatrack.campaign import load_campaign
        from ehatrack.campaign.tune import load_tune

        return load_tune(path) if "tune" in path.stem else load_campaign(path)
    if kind == "rig":
        from ehatrack.realtime.rig import load_rig

        return load_rig(path)
    from ehatrack.ident.data import load_data

    return load_data(path)


def _spec_file(tmp: Path) -> Path:
    from ehatrack.design.api import design_all
    from ehatrack.spec.files import save_spec

    return save_spec(design_all()["PID"], tmp / "pid.toml")


_COMMAND = {
    "spec": lambda p, tmp: ["export", str(p), "-o", str(tmp / "x.h")],
    "config": lambda p, tmp: ["reproduce", "--config", str(p), "--quiet", "--json", "--out", str(tmp)],
    "twin": lambda p, tmp: ["twin", "check", str(p)],
    "model": lambda p, tmp: ["design", "dsmc", "--model", str(p)],
    "data": lambda p, tmp: ["identify", str(p)],
    "rig": lambda p, tmp: ["run", str(_spec_file(tmp)), "--io", "sim:twin", "--rig", str(p), "--out", str(tmp / "o")],
    "campaign": lambda p, tmp: [
        "tune" if "tune" in p.stem else "campaign",
        str(p),
        "--out",
        str(tmp / "o"),
        "--workers",
        "0",
    ],
}
CASES = [(kind, name, fragment) for kind, files in EXPECTED.items() for name, fragment in files.items()]


def test_every_corpus_file_is_listed():
    on_disk = {(p.parent.name, p.name) for p in CORPUS.glob("*/*") if p.parent.name in EXPECTED}
    assert on_disk == {(k, n) for k, n, _ in CASES}


@pytest.mark.parametrize("kind,name,fragment", CASES, ids=[f"{k}/{n}" for k, n, _ in CASES])
def test_the_loader_refuses_it_with_its_message(kind, name, fragment):
    with pytest.raises(EhatrackError) as err:
        _load(kind, CORPUS / kind / name)
    msg = str(err.value)
    assert fragment in msg and "\n" not in msg, msg


@pytest.mark.parametrize("kind,name,fragment", CASES, ids=[f"{k}/{n}" for k, n, _ in CASES])
def test_the_command_line_refuses_it_in_one_line(kind, name, fragment, tmp_path, capsys):
    assert main(_COMMAND[kind](CORPUS / kind / name, tmp_path)) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("ehatrack: ")]
    assert len(err) == 1 and err[0].startswith("ehatrack: error: ") and fragment in err[0], err
