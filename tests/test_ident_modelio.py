"""Model files (TOML/JSON) and order selection."""

import json

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.errors import EhatrackError
from ehatrack.ident import arx, from_arrays, load_model, save_model, select_orders
from ehatrack.model.discrete import paper_model


@pytest.mark.parametrize("ext", ["toml", "json"])
def test_round_trip_of_a_model_and_a_result(tmp_path, ext):
    m = paper_model()
    back = load_model(save_model(m, tmp_path / f"m.{ext}"))
    np.testing.assert_allclose(back.num, m.num)
    np.testing.assert_allclose(back.den, m.den)
    assert back.ts == m.ts
    rng = np.random.default_rng(0)
    u = rng.standard_normal(500)
    res = arx(from_arrays(u, lfilter(m.num, m.den, u) * 0 + lfilter([0, 0.3, 0.1], [1, -0.5], u), ts=0.01), 1, 2, 1)
    p = save_model(res, tmp_path / f"r.{ext}")
    back = load_model(p)
    np.testing.assert_allclose(back.den, res.model.den)
    assert back.ts == 0.01


def test_paper_model_in_zinv_form(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text("[model]\nb = [-0.03093, 0.3836, -0.2738]\na = [1.0, -1.887, 1.056, -0.1695]\nnk = 1\nts = 0.005\n")
    m = load_model(p)
    np.testing.assert_allclose(m.num, paper_model().num)
    np.testing.assert_allclose(m.den, paper_model().den)


def test_identify_json_output_is_a_model_file(tmp_path):
    p = tmp_path / "x.json"
    p.write_text(json.dumps({"model": {"b": [0.5], "a": [1, -0.9], "nk": 2, "ts": 0.1}, "fpe": 1}))
    m = load_model(p)
    assert m.relative_degree == 2


@pytest.mark.parametrize(
    "body, msg",
    [
        ("[model]\nb=[1]\na=[2, 1]\nnk=1\nts=0.1\n", r"a\[0\] must be 1"),
        ("[model]\nb=[1]\na=[1, 0.5]\nnk=0\nts=0.1\n", "nk must be an integer >= 1"),
        ("[model]\nb=[1]\na=[1, 0.5]\nnk=1\nts=-1\n", "ts must be a positive"),
        ("[model]\nb=[1]\na=[1, 0.5]\nts=0.1\n", "no 'nk'"),
        ('[model]\nb=["x"]\na=[1, 0.5]\nnk=1\nts=0.1\n', "list of numbers"),
        ("[model]\nb=[0]\na=[1, 0.5]\nnk=1\nts=0.1\n", "numerator is zero"),
        ("[model\n", "not valid TOML"),
    ],
)
def test_bad_model_files(tmp_path, body, msg):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(EhatrackError, match=msg):
        load_model(p)
    with pytest.raises(EhatrackError, match="must end in"):
        load_model(tmp_path / "bad.txt") if (tmp_path / "bad.txt").write_text("x") else None


def test_nan_in_json_model(tmp_path):
    p = tmp_path / "m.json"
    p.write_text('{"b": [NaN], "a": [1, 0.5], "nk": 1, "ts": 0.1}')
    with pytest.raises(EhatrackError, match="non-finite"):
        load_model(p)


def test_order_selection_by_aic_and_fpe_finds_the_true_order():
    rng = np.random.default_rng(1)
    u = rng.standard_normal(6000)
    y = lfilter([0, 0.5, 0.4, 0.3], [1, -1.2, 0.61, -0.12], u)
    y = y + lfilter([1], [1, -1.2, 0.61, -0.12], 0.1 * rng.standard_normal(6000))
    d = from_arrays(u, y, ts=0.005)
    for crit in ("aic", "fpe"):
        sel = select_orders(d, "arx", na="1:5", nb="1:5", nk="1:2", criterion=crit)
        assert (sel.best.orders["na"], sel.best.orders["nb"], sel.best.orders["nk"]) == (3, 3, 1)
        assert len(sel.table) == 50
    with pytest.raises(EhatrackError, match="unknown criterion"):
        select_orders(d, "arx", criterion="bic")
