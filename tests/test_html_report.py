"""``ehatrack reproduce``'s report.html in headless Chromium, and honest labels in every report.

The page must render without console errors, every figure must load, and its
tables must hold the numbers of results.json (as shown, to their printed digits).
"""

from __future__ import annotations

import json
import re

import pytest

from ehatrack.cli import main
from ehatrack.model import paper


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quiet", "--out", str(out)]) == 0
    return out


def _row(table, first):
    rows = [r for r in table if r and r[0] == first]
    assert len(rows) == 1, f"no single row {first!r} in {table[:2]}"
    return rows[0]


def test_report_html_in_chromium(chromium, run_dir):
    doc = json.loads((run_dir / "results.json").read_text())
    pngs = sorted(p.name for p in run_dir.glob("*.png"))
    assert {"fig4_trajectory.png", "fig5_error.png", "fig6_control.png"} <= set(pngs)
    page = chromium.open(run_dir / "report.html", width=1280, height=900)
    assert page.errors == []
    assert len(page.images) == len(pngs)
    assert all(i["complete"] and i["width"] > 0 and i["height"] > 0 for i in page.images)
    # Table III: RMSE, max error and run status of every controller; the paper's RMSE for its three
    t3 = page.tables["table3"]
    header = t3[0]
    for name, res in doc["results"].items():
        row = dict(zip(header, _row(t3, name), strict=True))
        assert row[next(h for h in header if h.startswith("RMSE 0-200"))] == f"{res['rmse']:.4f}"
        assert row["RMSE 0-100 s (mm)"] == f"{res['rmse_first_100s']:.4f}"
        assert row["max |e| 0-200 s (mm)"] == f"{res['max_error']:.4f}"
        assert row["true max |e| 0-200 s (mm)"] == f"{res['max_error_true']:.4f}"
        assert row["quality"] == res["status"] == "ok"
        assert row["paper RMSE (mm)"] == (f"{doc['paper']['table3'][name]:.4f}" if name in paper.TABLE3 else "-")
    # Table II: every point, ours and the paper's
    t2 = page.tables["table2"]
    for i, point in enumerate(doc["trajectory"]["points"]):
        row = dict(zip(t2[0], _row(t2, f"{point:g}"), strict=True))
        for name, res in doc["results"].items():
            key = name if name in paper.TABLE2 else f"{name} (ext.)"
            assert row[key] == f"{res['sse'][i]:+.4f}"
            if name in paper.TABLE2:
                assert row[f"{name} paper"] == f"{doc['paper']['table2'][name][i]:+.4f}"
    # Table I: the designed gains as computed, the paper's column as printed
    t1 = page.tables["table1"]
    lqr = next(r for r in t1 if r[:2] == ["LQR", "k1, k2, k3"])
    assert lqr[2] == "[" + ", ".join(f"{k:.4f}" for k in paper.LQR_K) + "]"
    assert lqr[3].startswith("[" + ", ".join(f"{k:.4f}" for k in doc["design"]["lqr"]["K"]) + "]")
    q = next(r for r in t1 if r[:2] == ["DSMC", "q (1/s)"])
    assert q[2:] == [f"{paper.DSMC_Q:.4f}", f"{doc['design']['dsmc']['q']:.4f}"]
    # the settings of the run are on the page
    settings = {r[0]: r[1] for r in page.tables["settings"]}
    assert settings["plant"] == "twin" and settings["DSMC switching law"] == "sign"
    assert settings["config file"].startswith("none")
    # the paper's identification step: the paper's row as printed, the twin's fits as in results.json
    fits = doc["identification"]["twin"]["fits"]
    ti = page.tables["identification-table"]
    paper_row = dict(zip(ti[0], _row(ti, "paper: eq. (10), its bench"), strict=True))
    assert paper_row["FPE (mm²)"] == f"{paper.FPE:g}" and paper_row["val. simulation"].startswith("95.48 %")
    twin_row = dict(zip(ti[0], _row(ti, "twin (this run's bench)"), strict=True))
    assert twin_row["val. simulation"] == f"{fits['validation_simulation']:.2f} %"
    assert twin_row["fit to est. data (1-step)"] == f"{fits['estimation_prediction']:.2f} %"
    assert twin_row["FPE (mm²)"] == f"{fits['fpe']:.2g}"
    assert [r[0] for r in page.tables["identification-orders"][1:]] == [str(n) for n in range(1, 7)]
    assert "identification-experiment" in page.tables


def test_first_screen_says_which_ranking_each_design_model_gives(chromium, run_dir):
    """Before any scrolling, on a laptop and on a phone: the verdict on the paper's claim, with both design models."""
    doc = json.loads((run_dir / "results.json").read_text())
    r = doc["ranking"]
    given, integ = (next(c for c in r["cases"] if c["key"] == k) for k in ("as-given", "integrating"))
    for width, height, mobile in ((1280, 900, False), (390, 844, True)):
        page = chromium.open(run_dir / "report.html", width=width, height=height, mobile=mobile)
        first = page.first_screen
        assert "The paper's central claim, DSMC over LQR, survives on " + integ["label"] in first, first[:400]
        assert f"DSMC {integ['results']['DSMC']['rmse']:.4f} vs LQR {integ['results']['LQR']['rmse']:.4f} mm" in first
    # the ranking table right below: both design models, each controller once per model, ranked by RMSE
    page = chromium.open(run_dir / "report.html", width=1280, height=900)
    table = page.tables["ranking"]
    for case in (given, integ):
        rows = [row for row in table[1:] if row[0] == case["label"]]
        assert [row[2].removesuffix(" (ext.)") for row in rows] == case["ranking"]
        for row in rows:
            assert row[3] == f"{case['results'][row[2].removesuffix(' (ext.)')]['rmse']:.4f}"
    assert "moved to exactly 1" in page.text and "two-cycle" in page.text and "constant offset" in page.text


def test_report_reads_on_a_phone(chromium, run_dir, tmp_path):
    page = chromium.open(run_dir / "report.html", width=390, height=844, mobile=True)
    assert page.errors == []
    assert page.scroll_width <= page.client_width  # wide tables scroll in their box, not the page
    assert all(0 < i["shown"] <= 390 for i in page.images)


def test_report_md_beside_html(run_dir):
    md = (run_dir / "report.md").read_text()
    html = (run_dir / "report.html").read_text()
    for f in ("fig4_trajectory.png", "fig5_error.png", "fig6_control.png"):
        assert f"]({f})" in md
    assert "data:image/png;base64," in html and 'src="fig' not in html  # self-contained
    assert "## Where the paper contradicts itself" in md
    # the item that is no contradiction is listed apart
    contradictions = md.split("## Where the paper contradicts itself")[1].split("## What the paper does not say")[0]
    assert "not a contradiction" not in md and "LQR gain" not in contradictions
    assert "Table I's DSMC gain is its LQR gain" in md.split("## What the paper does not say")[1]


def test_paper_column_holds_the_papers_values_with_another_model(tmp_path):
    """With --model, the paper column still shows Table I as printed, and statements name their model."""
    from ehatrack.ident.modelio import save_model
    from ehatrack.model.discrete import DiscreteModel

    model = DiscreteModel([0.0, -0.028, 0.36, -0.26], [1.0, -1.88, 1.05, -0.168], 0.005, "bench-2")
    path = save_model(model, tmp_path / "bench2.toml")
    out = tmp_path / "out"
    assert main(["reproduce", "--quiet", "--plant", "linear", "--model", str(path), "--figures", "none",
                 "--out", str(out)]) == 0  # fmt: skip
    md = (out / "report.md").read_text()
    doc = json.loads((out / "results.json").read_text())
    assert "| DSMC | q (1/s) | 147.0254 |" in md
    assert "| LQR | k1, k2, k3 | [0.6140, -0.4611, 0.0826] |" in md
    assert "K_smc of Table I's C, q on bench-2" in md
    # a model file with a near-unit pole gets the treatment eq. (10) gets: designed on as given and integrating
    assert "ehatrack (on bench-2, integrating)" in md
    assert [c["label"] for c in doc["ranking"]["cases"]] == ["bench-2 as given", "bench-2 with its integrator at 1"]
    assert "bench-2's pole at" in doc["ranking"]["derivation"]
    # the K_smc ~ K_LQR statement is about eq. (10) and says so
    assert "on eq. (10), K_smc from Table I's C and q" in md
    assert doc["settings"]["model file"] == str(path)
    assert re.search(r"design model \| bench-2, integrating: num", md)


def test_diverging_run_is_reported_as_such(tmp_path):
    """A controller that loses the plant is marked as diverged, not ranked as a fit."""
    import numpy as np

    from ehatrack.experiment.metrics import tracking_metrics
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.runtime.simulate import SimulationResult
    from ehatrack.study.reproduce import run_status

    traj = paper_trajectory()
    n = traj.r.size
    y = traj.r + np.linspace(0, 400.0, n)  # runs away
    res = SimulationResult(traj.time, traj.r, y, y, np.full(n, 10.0), np.full(n, 10.0), np.zeros(n), np.zeros(n), "X")
    status = run_status(tracking_metrics(res, traj))
    assert status.startswith("diverged: true error reached 400 mm")
    ok = SimulationResult(traj.time, traj.r, traj.r, traj.r, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), "Y")
    assert run_status(tracking_metrics(ok, traj)) == "ok"
