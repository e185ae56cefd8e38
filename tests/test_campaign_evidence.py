"""Campaign evidence that reads: a sensitivity figure for a phone, confounded factors warned, independent draws."""

import struct
from types import SimpleNamespace

import numpy as np
import pandas as pd

from ehatrack.campaign import campaign_from_dict, run_campaign
from ehatrack.campaign.plan import make_plan
from ehatrack.campaign.report import confounding


def _campaign(sampling=None) -> dict:
    d = {
        "campaign": {"name": "ev", "seed": 3, "draws": 3, "combine": "one-at-a-time"},
        "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
        "controllers": {"LQR": {"design": "lqr"}, "PID": {"design": "pid"}},
        "grid": {"supply_bar": {"values": [70.0, 90.0]}, "force_n": {"values": [0.0, 200.0]}},
        "random": {
            "mass": {"params": ["mass_kg"], "dist": "uniform", "low": 0.8, "high": 1.4, "relative": True},
            "delay_s": {"dist": "uniform", "low": 0.0, "high": 0.002},
            "laminar_transition_bar": {"dist": "uniform", "low": 1.0, "high": 3.0},
        },
        "metrics": {"names": ["rmse_true", "max_error_true", "control_tv"]},
    }
    if sampling:
        d["campaign"]["sampling"] = sampling
    return d


def _png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    return struct.unpack(">II", head[16:24])


def test_reused_draws_are_warned_and_independent_sampling_draws_anew(tmp_path):
    common = make_plan(campaign_from_dict(_campaign()))
    masses = {r.factors["mass"] for r in common.runs}
    assert len(masses) == 3  # 3 draws reused at each of the 4 grid points
    indep = make_plan(campaign_from_dict(_campaign("independent")))
    assert len({r.factors["mass"] for r in indep.runs}) == 4 * 3
    assert len({r.seed for r in indep.runs}) == 4 * 3
    # the run ids of the common plan do not change with the new key (a stored campaign resumes)
    again = make_plan(campaign_from_dict(_campaign("common")))
    assert [r.run_id for r in again.runs] == [r.run_id for r in common.runs]

    res = run_campaign(campaign_from_dict(_campaign()), out=tmp_path / "c", progress=False)
    md = (tmp_path / "c" / "report.md").read_text()
    assert "the same 3 random draws are reused at each of the 4 grid points" in md
    assert 'sampling = "independent"' in md
    res = run_campaign(campaign_from_dict(_campaign("independent")), out=tmp_path / "i", progress=False)
    md = (tmp_path / "i" / "report.md").read_text()
    assert "reused" not in md
    # the sensitivity figure reads on a phone: about 900 px wide at most, whatever the number of factors
    w, h = _png_size(tmp_path / "i" / "sensitivity.png")
    assert w <= 1000 and h > w
    w, _ = _png_size(tmp_path / "i" / "distributions.png")
    assert w <= 1100
    assert res.failed == 0


def test_factors_correlated_over_the_limit_are_warned():
    rng = np.random.default_rng(0)
    a = rng.uniform(size=40)
    frame = pd.DataFrame(
        {
            "controller": "LQR",
            "trajectory": "t",
            "point": 0,
            "error": None,
            "factor.a": a,
            "factor.b": 2 * a + 0.01 * rng.uniform(size=40),  # rho ~ 1 with a
            "factor.c": rng.uniform(size=40),
        }
    )
    camp = SimpleNamespace(random=(1,), draws=40, sampling="common")
    out = confounding(frame, ["factor.a", "factor.b", "factor.c"], camp)
    assert len(out) == 1 and out[0].startswith("factors a and b are confounded: rank correlation +1.00")
    assert confounding(frame, ["factor.a", "factor.c"], camp) == []


def test_a_standard_name_means_its_structure_everywhere():
    """DSMC+DOB is reproduce's sign-switching DSMC with a disturbance estimate; no campaign calls another one so."""
    import pytest

    from ehatrack.design.api import DesignParams
    from ehatrack.design.names import standard_name
    from ehatrack.fileformat import FileNote
    from ehatrack.study.reproduce import extension_designs

    # files written before the names meant one structure still load: under a name of their own, with a note
    d = _campaign()
    d["controllers"] = {"DSMC+DOB": {"design": "dsmc", "switching": "boundary", "boundary": 2.0,
                                     "disturbance_noise": 0.01}}  # fmt: skip
    with pytest.warns(FileNote, match=r'DSMC\+DOB is ehatrack\'s name for design = "dsmc", switching = "sign", '
                      r"with a disturbance estimate .*this one has .*switching = \"boundary\""
                      r".*read as 'DSMC\+DOB-boundary'"):  # fmt: skip
        assert [c.name for c in campaign_from_dict(d).controllers] == ["DSMC+DOB-boundary"]
    d["controllers"] = {"LQR": {"design": "lqr", "disturbance_noise": 0.01}}
    with pytest.warns(FileNote, match=r'call it "LQR\+DOB".*read as \'LQR\+DOB\''):
        c = campaign_from_dict(d).controllers[0]
    assert (c.name, c.given_name) == ("LQR+DOB", "LQR")
    d["controllers"] = {"DSMC+DOB": {"design": "dsmc", "disturbance_noise": 0.01, "dsmc_rho": 100.0}}
    assert [c.name for c in campaign_from_dict(d).controllers] == ["DSMC+DOB"]  # parameters may differ
    # reproduce's extensions carry exactly these names
    for name in extension_designs(None, DesignParams()):
        kind = "dsmc" if name.startswith("DSMC") else "lqr"
        assert standard_name(kind, DesignParams(disturbance_noise=0.01)) == name
