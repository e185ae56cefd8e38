"""Files outlive releases: every file kind loads every layout it ever had (tests/corpus/released).

The files were written by earlier commits' own code (see ``released.toml``); a
file in an older form loads with a note (:class:`ehatrack.fileformat.FileNote`)
and the same content, and the command line prints that note as one line.
"""

from __future__ import annotations

import json
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.errors import EhatrackError
from ehatrack.fileformat import KINDS, FileNote, read_header

RELEASED = Path(__file__).resolve().parent / "corpus" / "released"
MANIFEST = tomllib.loads((RELEASED / "released.toml").read_text())
CASES = [(kind, name, entry.get("note", "")) for kind, files in MANIFEST.items() for name, entry in files.items()]


def _path(kind: str, name: str) -> Path:
    return RELEASED / (name if "/" in name else f"{kind}/{name}")


def _load(kind: str, path: Path):
    if kind == "spec":
        from ehatrack.spec.files import load_spec

        return load_spec(path)
    if kind == "model":
        from ehatrack.ident.modelio import load_model

        return load_model(path)
    if kind == "twin":
        from ehatrack.twin.params import load_params

        return load_params(path)
    if kind == "experiment":
        from ehatrack.experiment.config import load_config

        return load_config(path)
    if kind == "campaign":
        from ehatrack.campaign import load_campaign

        return load_campaign(path)
    from ehatrack.realtime.rig import load_rig

    return load_rig(path)


def _read(path: Path) -> dict:
    return tomllib.loads(path.read_text()) if path.suffix == ".toml" else json.loads(path.read_text())


def test_format_names_are_the_file_kinds_and_never_change():
    # a renamed format orphans every file written before: these names are frozen
    assert {k: v.name for k, v in KINDS.items()} == {
        "spec": "ehatrack.spec",
        "model": "ehatrack.model",
        "twin": "ehatrack.twin",
        "experiment": "ehatrack.experiment",
        "campaign": "ehatrack.campaign",
        "rig": "ehatrack.rig",
    }
    assert KINDS["model"].aliases.keys() == {"ehatrack.model.discrete"}


def test_every_released_file_is_listed():
    on_disk = {p.relative_to(RELEASED).as_posix() for p in RELEASED.rglob("*") if p.is_file()} - {"released.toml"}
    listed = {_path(k, n).relative_to(RELEASED).as_posix() for k, n, _ in CASES}
    assert on_disk == listed
    assert {k for k, _, _ in CASES} == set(KINDS), "a file of each kind"


@pytest.mark.parametrize("kind,name,note", CASES, ids=[f"{k}/{n}" for k, n, _ in CASES])
def test_a_released_file_loads_with_its_note(kind, name, note, tmp_path):
    path = _path(kind, name)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        loaded = _load(kind, path)
    notes = [str(w.message) for w in got if issubclass(w.category, FileNote)]
    if note:
        assert len(notes) == 1 and note in notes[0] and path.name in notes[0], notes
    else:
        assert notes == []
    doc = _read(path)
    if kind == "spec":
        from ehatrack.spec.files import load_spec, save_spec

        again = load_spec(save_spec(loaded, tmp_path / path.name))
        assert again.to_dict() == loaded.to_dict()
        if "law" in doc:
            assert np.array_equal(loaded.k, doc["law"]["k"]) and loaded.k_sw == doc["law"]["k_sw"]
        if "pid" in doc:
            assert loaded.kp == doc["pid"]["kp"]
    elif kind == "model":
        m = doc.get("model", doc)
        assert np.allclose(np.trim_zeros(loaded.num, "f"), m["b"], rtol=0, atol=0)
        assert loaded.ts == m["ts"]


def test_a_file_saved_today_names_its_kind_and_version(tmp_path):
    from ehatrack.design.api import design_all
    from ehatrack.ident.modelio import save_model
    from ehatrack.model.discrete import paper_model
    from ehatrack.spec.files import save_spec
    from ehatrack.twin.params import default_params, save_params

    files = {
        "spec": save_spec(design_all()["DSMC"], tmp_path / "s.toml"),
        "model": save_model(paper_model(), tmp_path / "m.json"),
        "twin": save_params(default_params(), tmp_path / "t.toml"),
    }
    for kind, path in files.items():
        doc = _read(path)
        assert (doc["format"], doc["version"]) == (KINDS[kind].name, KINDS[kind].version)
        assert list(doc)[:2] == ["format", "version"]
        with warnings.catch_warnings():
            warnings.simplefilter("error", FileNote)
            _load(kind, path)


def test_the_command_line_prints_the_note_once_and_goes_on(tmp_path, capsys):
    model = _path("model", "92c3d44-model.toml")
    assert main(["design", "dsmc", "--model", str(model), "-o", str(tmp_path / "s.toml")]) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if line.startswith("ehatrack: note: ")]
    assert len(notes) == 1 and "92c3d44-model.toml" in notes[0] and "not changed" in notes[0], err
    assert (tmp_path / "s.toml").is_file()


@pytest.mark.parametrize(
    "doc,kind,fragment",
    [
        ({"format": "ehatrack.spec", "model": {}}, "model", "this is a controller spec, not a model file"),
        ({"format": "ehatrack.model.continuous"}, "model", 'format "ehatrack.model.continuous" is no file kind'),
        ({"format": "ehatrack.twin", "version": 2}, "twin", "version 2, written by a newer ehatrack"),
        ({"version": 10**400}, "twin", "version an integer of 401 digits, written by a newer ehatrack"),
        ({"format": "ehatrack.rig", "version": 0}, "rig", "whole number from 1"),
        ({"format": "ehatrack.rig", "version": True}, "rig", "whole number from 1"),
        ({"format": "ehatrack.experiment"}, "spec", "this is an experiment config, not a controller spec"),
    ],
)
def test_a_header_that_does_not_fit_is_one_line(doc, kind, fragment):
    with pytest.raises(EhatrackError) as err:
        read_header(doc, kind, "f.toml")
    assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_campaign_reads_an_experiment_config_and_the_other_way_round():
    # a campaign holds an experiment's tables; either file may be given where the other is read
    version, body = read_header(
        {"format": "ehatrack.experiment", "plant": {}}, "campaign", "f.toml", also=("experiment",)
    )
    assert version == 1 and body == {"plant": {}}
