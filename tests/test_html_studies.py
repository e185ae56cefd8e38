"""The robustness and variants reports in headless Chromium: no console error, every figure loads,
the tables hold the study's numbers."""

from __future__ import annotations

import math

import pytest

from ehatrack.design.api import DesignParams, design_all
from ehatrack.experiment.plant_config import PlantConfig
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.model.discrete import paper_model


@pytest.fixture(scope="module")
def short_traj():
    return point_to_point((40.0, 60.0), ts=0.005, start=30.0, duration=20.0, transition=2.0)


def _check_page(chromium, page, n_images=1):
    check = chromium.open(page, width=1280, height=900)
    assert check.errors == []
    assert len(check.images) == n_images and all(i["complete"] and i["width"] > 0 for i in check.images)
    phone = chromium.open(page, width=390, height=844, mobile=True)
    assert phone.errors == [] and phone.scroll_width <= phone.client_width
    return check


def test_variants_report(chromium, tmp_path, short_traj):
    from ehatrack.study.variants import compare_variants, write_variants

    grid = {
        "feedforward": ("zpetc",),
        "switching": (("sign", 0.0), ("boundary", 2.0)),
        "disturbance_noise": (0.0, 0.01),
    }
    res = compare_variants(short_traj, PlantConfig(kind="linear"), grid=grid, progress=False)
    files = write_variants(res, tmp_path)
    assert {f.name for f in files} == {"variants.png", "variants.md", "variants.html"}
    table = _check_page(chromium, tmp_path / "variants.html").tables["variants"]
    header, rows = table[0], table[1:]
    assert len(rows) == len(res.rows) == 4
    for r in res.rows:
        row = next(dict(zip(header, x, strict=True)) for x in rows
                   if x[:3] == [r["feedforward"], r["switching"], r["observer"]])  # fmt: skip
        assert row["RMSE (mm)"] == f"{r['rmse']:.4f}" and row["control TV (V)"] == f"{r['control_tv']:.1f}"
    # sorted by RMSE as the console table
    rmse = [float(x[3]) for x in rows]
    assert rmse == sorted(rmse)
    assert "failed" not in res.table() and res.table().splitlines()[0].split()[:2] == ["feedforward", "switching"]


def test_robustness_report(chromium, tmp_path, short_traj):
    from ehatrack.study.robustness import Variation, robustness_study, write_robustness

    specs = design_all(paper_model(), DesignParams())
    specs = {k: specs[k] for k in ("DSMC", "PID")}
    var = (Variation("supply pressure", "bar", (60.0, 100.0), ("supply_bar",)),)
    res = robustness_study(specs, short_traj, PlantConfig(kind="twin"), var, progress=False)
    files = write_robustness(res, tmp_path)
    assert {f.name for f in files} == {"robustness.png", "robustness.md", "robustness.html"}
    table = _check_page(chromium, tmp_path / "robustness.html").tables["robustness"]
    header = table[0]
    for r in res.rows:
        row = next(dict(zip(header, x, strict=True)) for x in table[1:] if x[1] == f"{r['value']:g} bar")
        assert not math.isnan(r["rmse"]) and row[f"{r['controller']} RMSE (mm)"] == f"{r['rmse']:.4f}"
        assert row[f"{r['controller']} worst |SSE| (mm)"] == f"{r['worst_sse']:.4f}"


def test_diverging_variant_is_flagged():
    from ehatrack.study.variants import VariantsResult

    rows = [
        {"feedforward": "zpetc", "switching": "sign", "observer": "plain", "rmse": 0.2, "max_error": 0.5,
         "worst_sse": 0.01, "control_tv": 10.0},
        {"feedforward": "zmetc", "switching": "sign", "observer": "plain", "rmse": 30.0, "max_error": 76.0,
         "worst_sse": 5.0, "control_tv": 10.0, "status": "diverged: error reached 76 mm, over half the 90 mm span"},
    ]  # fmt: skip
    res = VariantsResult(rows)
    assert res.warnings() == ["zmetc / sign / plain: diverged: error reached 76 mm, over half the 90 mm span"]
