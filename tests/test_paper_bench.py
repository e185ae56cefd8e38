"""The paper's bench reconstructed: the shipped twin file gives the table its fit reported; the table fit
recovers known parameters; the file and the study through the CLI."""

import json

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import paper_trajectory, point_to_point
from ehatrack.model import paper
from ehatrack.model.discrete import DiscreteModel
from ehatrack.study.paper_bench import (
    CONTROLLERS,
    PLAUSIBLE,
    bench_designs,
    bench_table,
    paper_entries,
    shipped_params,
    shipped_table,
)
from ehatrack.twin import default_params, load_params
from ehatrack.twin.fit import FREE_PARAMETERS, TableEntry, fit_table


def _design_model(doc) -> DiscreteModel:
    m = doc["design_model"]
    return DiscreteModel(np.array(m["num"]), np.array(m["den"]), m["ts"], name=m["name"])


def test_shipped_bench_reproduces_its_fitted_table():
    """The shipped twin file, run through the three controllers on the paper's trajectory, gives the
    table the fit reported (every entry), and that table is the paper's entries beside the twin's."""
    doc = shipped_table()
    params = shipped_params()
    specs = bench_designs(_design_model(doc))
    got = bench_table(params, specs, paper_trajectory(params.sample_time_s))
    rows = doc["fit"]["entries"]
    assert {r["key"] for r in rows} == set(got) and len(rows) == 3 + 3 * 9
    for r in rows:
        assert got[r["key"]] == pytest.approx(r["twin"], rel=1e-3, abs=2e-4), r["key"]
    published = {e.key: e.published for e in paper_entries()}
    assert all(r["published"] == published[r["key"]] for r in rows)
    assert [r["published"] for r in rows if r["table"] == "Table III"] == [paper.TABLE3[c] for c in CONTROLLERS]
    # every fitted parameter is the file's and lies in the range the report says was allowed
    for p in doc["fit"]["parameters"]:
        lo, hi = doc["fit"]["bounds"][p["name"]]
        assert getattr(params, p["name"]) == pytest.approx(p["value"], rel=1e-9)
        assert lo <= p["value"] <= hi
        if p["name"] in PLAUSIBLE:
            assert (lo, hi) == (PLAUSIBLE[p["name"]].low, PLAUSIBLE[p["name"]].high)


def test_table_fit_recovers_a_known_bench():
    """A table made by a twin with a known overlap and sensor noise (short run): the fit finds both from the
    shipped twin's values, through fit_table's screen and least squares."""
    traj = point_to_point([40.0, 60.0, 30.0], duration=24.0, transition=1.0)
    specs = bench_designs()
    truth = default_params().replace(overlap=0.05, noise_mm=0.06)
    table = bench_table(truth, specs, traj)
    entries = [TableEntry(k, v, 0.02 * abs(v) if k.startswith("III") else 0.02) for k, v in table.items()]

    def evaluate(p):
        return bench_table(p, specs, traj)

    res = fit_table(
        entries,
        evaluate,
        default_params(),
        ["overlap", "noise_mm"],
        bounds={"overlap": (0.0, 0.1), "noise_mm": (0.005, 0.2)},
        screen=8,
        refine=1,
        max_evaluations=120,
    )
    got = dict(zip(res.fit.names, res.fit.values, strict=True))
    assert got["overlap"] == pytest.approx(0.05, abs=0.003)
    assert got["noise_mm"] == pytest.approx(0.06, abs=0.006)
    assert res.fit.cost < 1e-2 * res.fit.initial_cost
    rows = res.rows()
    assert len(rows) == len(entries) and max(abs(r["scaled_error"]) for r in rows) < 1.0
    assert len(res.screen) == 8 and res.screen[0]["cost"] <= res.screen[-1]["cost"]
    assert [s["from"] for s in res.starts] == ["given", "screen"]


def test_table_fit_refuses_bad_targets_and_ranges():
    p = default_params()

    def ev(q):
        return {"a": q.overlap, "b": 2 * q.overlap, "c": 0.0}

    good = [TableEntry("a", 0.05, 0.01), TableEntry("b", 0.1, 0.01), TableEntry("c", 0.0, 0.01)]
    with pytest.raises(EhatrackError, match="no table entry"):
        fit_table([], ev, p, ["overlap"])
    with pytest.raises(EhatrackError, match="used twice"):
        fit_table([*good, TableEntry("a", 0.0, 1.0)], ev, p, ["overlap"])
    with pytest.raises(EhatrackError, match="scale positive"):
        TableEntry("x", 1.0, 0.0)
    with pytest.raises(EhatrackError, match="range of overlap"):
        fit_table(good, ev, p, ["overlap"], bounds={"overlap": (0.0, 0.9)})
    with pytest.raises(EhatrackError, match="range of overlap"):
        fit_table(good, ev, p, ["overlap"], bounds={"overlap": (0.05, 0.01)})
    with pytest.raises(EhatrackError, match="cannot be fitted"):
        fit_table(good, ev, p, ["stroke_mm"])
    res = fit_table(good, ev, p, ["overlap"], bounds={"overlap": (0.0, 0.1)}, max_evaluations=40)
    assert res.fit.values[0] == pytest.approx(0.05, abs=1e-6)


def test_plausible_ranges_lie_within_the_fit_and_file_ranges():
    from ehatrack.twin.params import SCHEMA

    for name, r in PLAUSIBLE.items():
        fp = FREE_PARAMETERS[name]
        hi = default_params().sample_time_s if fp.high is None else fp.high
        assert fp.low <= r.low < r.high <= hi, name
        key = SCHEMA[name]
        assert key.lo <= r.low and r.high <= key.hi, name
        assert r.why


def test_twin_params_bench_paper(tmp_path, capsys):
    """`twin params --bench paper` prints and writes the shipped reconstructed bench; it loads as a twin file
    and `twin check` accepts it; the default is still the calibrated bench."""
    assert main(["twin", "params", "--bench", "paper"]) == 0
    printed = capsys.readouterr().out
    assert "paper-bench" in printed and "[valve]" in printed
    out = tmp_path / "paper.toml"
    assert main(["twin", "params", "--bench", "paper", "-o", str(out)]) == 0
    assert "reconstructed paper bench" in capsys.readouterr().out
    assert out.read_text() == printed
    assert load_params(out) == shipped_params()
    assert main(["twin", "check", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ok"] is True
    assert main(["twin", "params"]) == 0
    assert load_params(_write(tmp_path / "d.toml", capsys.readouterr().out)) == default_params()
    assert main(["twin", "params", "--bench", "paper", "-o", str(out)]) == 2  # exists: refused
    assert "exists" in capsys.readouterr().err


def _write(path, text):
    path.write_text(text)
    return path


def test_paper_bench_cli_refuses_bad_options(capsys):
    for argv, msg in (
        (["--screen", "-1"], "--screen"),
        (["--max-evaluations", "3"], "--max-evaluations"),
        (["--table2-scale", "0"], "--table2-scale"),
        (["--free", "stroke_mm"], "cannot be fitted"),
    ):
        assert main(["twin", "paper-bench", "--quiet", *argv]) == 2
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err


@pytest.mark.slow
def test_paper_bench_cli_writes_the_report(tmp_path, capsys):
    """A small fit through the CLI: twin file, JSON, figure, HTML and markdown with every entry."""
    out = tmp_path / "pb"
    argv = [
        "twin",
        "paper-bench",
        "--free",
        "overlap,noise_mm",
        "--screen",
        "2",
        "--refine",
        "1",
        "--max-evaluations",
        "12",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "Table III within 15 %" in text
    doc = json.loads((out / "paper_bench.json").read_text())
    assert len(doc["fit"]["entries"]) == 30
    assert load_params(out / "paper_bench.toml").overlap == pytest.approx(doc["fit"]["parameters"][0]["value"])
    html = (out / "report.html").read_text()
    assert 'id="entries"' in html and "Verdict" in html and "data:image/png;base64" in html
    md = (out / "report.md").read_text()
    assert "PID steady-state error, point 6 (90 mm)" in md and "paper_bench.png" in md


def test_pid_gain_margin_agrees_with_the_design_margins():
    """The PID margin the report quotes (python-control's margin of C(z) P(z)) is loop_margins' on eq. (10); on
    the twin's small-signal model it lies near it (the twin is calibrated to eq. (10) up to 30 Hz)."""
    from ehatrack.design.margins import loop_margins
    from ehatrack.design.pid import PIDGains
    from ehatrack.model.discrete import paper_model
    from ehatrack.study.paper_bench import pid_gain_margin_db

    pid = bench_designs()["PID"]
    m = paper_model()
    c_num, c_den = PIDGains(pid.kp, pid.ki, pid.kd, pid.alpha).polynomials()
    gm = loop_margins(np.polymul(c_num, m.num), np.polymul(c_den, m.den), m.ts).gain_margin
    assert pid_gain_margin_db(pid) == pytest.approx(20 * np.log10(gm), abs=1e-6)
    assert abs(pid_gain_margin_db(pid, default_params()) - 20 * np.log10(gm)) < 2.0
