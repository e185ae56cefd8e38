"""Data handling: CSV/.mat with named columns, time checks, detrending, splitting, excitation."""

import numpy as np
import pytest
from scipy.io import savemat

from ehatrack.errors import EhatrackError
from ehatrack.ident import (
    check_excitation,
    detrend,
    excitation_order,
    from_arrays,
    load_data,
    multisine,
    prbs,
    split,
)


def _csv(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(n=50, ts=0.005):
    t = ts * np.arange(n)
    u = np.sin(np.arange(n))
    y = np.cos(np.arange(n))
    return t, u, y


def test_csv_named_columns_and_sample_time(tmp_path):
    t, u, y = _rows()
    lines = ["# a comment", "time,valve,pos,r"] + [f"{a},{b},{c},1" for a, b, c in zip(t, u, y, strict=True)]
    d = load_data(_csv(tmp_path, "\n".join(lines)), input="valve", output="pos", time="time")
    assert d.n == 50 and d.ts == pytest.approx(0.005)
    np.testing.assert_allclose(d.u, u)
    assert d.input_name == "valve" and "r" in d.extra


def test_csv_without_time_needs_ts(tmp_path):
    p = _csv(tmp_path, "u,y\n1,2\n3,4\n5,6\n")
    with pytest.raises(EhatrackError, match="no time column"):
        load_data(p)
    assert load_data(p, ts=0.01).ts == 0.01


@pytest.mark.parametrize(
    "t, msg",
    [
        ("0,0.005,0.010,0.020,0.025", "not uniform"),
        ("0,0.005,0.004,0.010,0.015", "time must increase"),
        ("0,0.005,0.005,0.010,0.015", "time must increase"),
    ],
)
def test_bad_time_is_rejected(tmp_path, t, msg):
    rows = "\n".join(f"{v},1,{i}" for i, v in enumerate(t.split(",")))
    with pytest.raises(EhatrackError, match=msg):
        load_data(_csv(tmp_path, "t,u,y\n" + rows))


@pytest.mark.parametrize("cell, msg", [("nan", "non-finite"), ("inf", "non-finite"), ("abc", "not a number")])
def test_bad_values_are_rejected(tmp_path, cell, msg):
    text = f"t,u,y\n0,1,2\n0.1,{cell},3\n0.2,1,4\n"
    with pytest.raises(EhatrackError, match=msg):
        load_data(_csv(tmp_path, text))


def test_missing_column_and_missing_file(tmp_path):
    with pytest.raises(EhatrackError, match=r"no column 'y'.*columns: t, u, z"):
        load_data(_csv(tmp_path, "t,u,z\n0,1,2\n0.1,1,2\n"))
    with pytest.raises(EhatrackError, match="no such data file"):
        load_data(tmp_path / "missing.csv")
    with pytest.raises(EhatrackError, match="first row must name"):
        load_data(_csv(tmp_path, "0,1,2\n0.1,1,2\n"))


def test_mat_file(tmp_path):
    t, u, y = _rows()
    p = tmp_path / "d.mat"
    savemat(p, {"t": t[:, None], "u": u, "y": y})
    d = load_data(p)
    np.testing.assert_allclose(d.y, y)
    assert d.ts == pytest.approx(0.005)
    savemat(p, {"Ts": 0.01, "u": u, "y": y})
    assert load_data(p, time=None).ts == 0.01


def test_caller_arrays_never_modified_and_data_immutable():
    u = np.arange(20.0)
    y = np.arange(20.0) ** 2
    u0, y0 = u.copy(), y.copy()
    d = from_arrays(u, y, ts=0.1)
    dd = detrend(d, "linear")
    detrend(d, "constant")
    split(d, 0.5)
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(y, y0)
    assert np.shares_memory(d.u, u) is False
    with pytest.raises(ValueError):
        d.u[0] = 5.0
    assert abs(dd.u).max() < 1e-9


def test_detrend_records_the_operating_point():
    d = from_arrays(np.full(10, 2.0) + np.arange(10) % 2, np.full(10, 150.0) + np.arange(10) % 3, ts=1)
    dd = detrend(d)
    assert dd.u_offset == pytest.approx(2.5) and abs(dd.u.mean()) < 1e-12
    assert dd.y_offset == pytest.approx(d.y.mean())
    with pytest.raises(EhatrackError, match="unknown detrend"):
        detrend(d, "quadratic")


def test_split():
    d = from_arrays(np.arange(100.0), np.arange(100.0), ts=0.5, t=0.5 * np.arange(100) + 3.0)
    a, b = split(d, 0.7)
    assert a.n == 70 and b.n == 30 and b.t0 == pytest.approx(3.0 + 70 * 0.5)
    with pytest.raises(EhatrackError):
        split(d, 1.0)


def test_prbs_and_multisine():
    p = prbs(1000, 2.0, hold=3, seed=1)
    assert set(np.unique(p)) == {-2.0, 2.0}
    runs = np.diff(np.flatnonzero(np.diff(p) != 0))
    assert runs.min() % 3 == 0
    assert abs(p.mean()) < 0.2
    assert excitation_order(prbs(4000, seed=2), 20) == 20
    m = multisine(2000, 0.005, 1.0, 20.0, amplitude=3.0)
    assert np.max(np.abs(m)) == pytest.approx(3.0)
    spec = np.abs(np.fft.rfft(m))
    f = np.fft.rfftfreq(2000, 0.005)
    assert spec[(f > 25)].max() < 1e-6 * spec.max()


def test_excitation_orders_and_check():
    k = np.arange(2000)
    assert excitation_order(np.sin(0.3 * k), 10) == 2
    assert excitation_order(np.ones(100), 5) == 1
    assert excitation_order(np.zeros(100), 5) == 0
    with pytest.raises(EhatrackError, match="constant"):
        check_excitation(np.ones(100), 2)
    with pytest.raises(EhatrackError, match="persistently exciting of order 2"):
        check_excitation(np.sin(0.3 * k), 3)
    assert check_excitation(np.sin(0.3 * k), 2, 2)  # a warning, not an error
    assert check_excitation(prbs(2000), 3, 3) == []
