"""The experiment on the twin (default plant) and the robustness study."""

import json

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.errors import EhatrackError
from ehatrack.experiment.plant_config import DEFAULT_PLANT, PlantConfig
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.study.robustness import Variation, robustness_study


def test_reproduce_defaults_to_the_twin_and_says_so(tmp_path, capsys):
    assert DEFAULT_PLANT == "twin"
    assert main(["reproduce", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["plant"]["kind"] == "twin" and "63/30/300" in doc["plant"]["description"]
    res = doc["results"]
    assert {"DSMC", "LQR", "PID", "DSMC+DOB", "LQR+DOB"} <= set(res)
    # the disturbance estimate removes the steady-state error plain state feedback leaves
    assert max(map(abs, res["DSMC+DOB"]["sse"])) < 0.2 * max(map(abs, res["DSMC"]["sse"]))


def test_robustness_study_small():
    specs = design_all()
    specs.pop("PID")
    traj = point_to_point([60.0, 120.0], start=60.0, duration=10.0, transition=1.0, ts=0.005)
    var = (
        Variation("supply pressure", "bar", (60.0, 100.0), ("supply_bar",)),
        Variation("moving mass", "x nominal", (3.0,), ("mass_kg",), True),
    )
    out = robustness_study(specs, traj, PlantConfig(kind="twin"), var, progress=False)
    assert len(out.rows) == 3 * 2
    assert all(r["ok"] and np.isfinite(r["rmse"]) for r in out.rows)
    # higher supply pressure means more flow per volt: the runs differ
    lo = next(r for r in out.rows if r["value"] == 60.0 and r["controller"] == "LQR")
    hi = next(r for r in out.rows if r["value"] == 100.0 and r["controller"] == "LQR")
    assert lo["rmse"] != hi["rmse"]
    assert "supply pressure" in out.table()
    with pytest.raises(EhatrackError, match="twin"):
        robustness_study(specs, traj, PlantConfig(kind="linear"), var, progress=False)
    with pytest.raises(EhatrackError, match="unknown twin parameter"):
        robustness_study(
            specs, traj, PlantConfig(kind="twin"), (Variation("x", "-", (1.0,), ("nope",)),), progress=False
        )


@pytest.mark.slow
def test_robustness_cli_full(tmp_path, capsys):
    assert main(["robustness", "--quiet", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["rows"]) == 18 * 5
    assert (tmp_path / "robustness.png").stat().st_size > 0


def test_variants_small_grid_and_cli(tmp_path, capsys):
    from ehatrack.study.variants import compare_variants

    traj = point_to_point([60.0, 80.0], start=60.0, duration=8.0, transition=1.0, ts=0.005)
    grid = {"feedforward": ("zpetc", "zmetc"), "switching": (("boundary", 2.0),), "disturbance_noise": (0.01,)}
    res = compare_variants(traj, PlantConfig(kind="linear"), grid=grid, progress=False)
    assert [r["feedforward"] for r in res.rows] == ["zpetc", "zmetc"]
    # ZPETC's zero phase beats ZMETC's zero-magnitude (phase error) on a smooth move
    assert res.rows[0]["rmse"] < res.rows[1]["rmse"]
    assert main(["variants", "--plant", "linear", "--quiet", "--json", "--transition", "1.0"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["rows"]) == 18
