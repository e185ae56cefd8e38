"""Trajectories and metrics against hand-computed values."""

import numpy as np
import pytest

from ehatrack import EhatrackError
from ehatrack.experiment.metrics import rmse, steady_state_errors
from ehatrack.experiment.trajectory import PAPER_POINTS, from_csv, paper_trajectory, point_to_point


def test_paper_trajectory_shape():
    tr = paper_trajectory()
    assert tr.r.size == 40000 and tr.ts == 0.005 and tr.points == PAPER_POINTS
    seg = 200.0 / 9
    for i, p in enumerate(PAPER_POINTS):
        t0, t1 = tr.hold_windows[i]
        assert np.isclose(t1 - t0, 1.0) and np.isclose(t1, (i + 1) * seg)
        sel = (tr.time >= t0) & (tr.time < t1)
        assert np.allclose(tr.r[sel], p)
    # smooth: the largest step per sample is the quintic's peak slope
    peak = 1.875 * 80.0 / 2.0 * tr.ts  # 100 -> 20 mm in 2 s
    assert np.max(np.abs(np.diff(tr.r))) <= peak * 1.001


@pytest.mark.parametrize(
    "kw,msg",
    [
        (dict(points=[40, 350]), "outside the stroke"),
        (dict(points=[-5]), "outside the stroke"),
        (dict(points=[]), "at least one"),
        (dict(points=[10, 20], duration=3.0, transition=2.0), "do not fit"),
        (dict(points=[10], ts=0.0), "ts"),
    ],
)
def test_bad_trajectories(kw, msg):
    with pytest.raises(EhatrackError, match=msg):
        point_to_point(**kw)


def test_csv_reference(tmp_path):
    p = tmp_path / "ref.csv"
    p.write_text("t,r\n0,1\n0.005,2\n0.01,3\n")
    tr = from_csv(p, 0.005)
    assert np.array_equal(tr.r, [1, 2, 3])
    p.write_text("t,r\n0,1\n0.005,2\n0.02,3\n")
    with pytest.raises(EhatrackError, match="not uniform"):
        from_csv(p, 0.005)
    p.write_text("t,r\n0,1\n0.005,400\n")
    with pytest.raises(EhatrackError, match="stroke"):
        from_csv(p, 0.005)
    p.write_text("t,x\n0,1\n")
    with pytest.raises(EhatrackError, match="no column"):
        from_csv(p, 0.005)


def test_metrics_by_hand():
    t = np.arange(10) * 0.5
    e = np.array([1, -1, 2, 0, 0, 3, -3, 1, 1, 1], dtype=float)
    assert np.isclose(rmse(e), np.sqrt(np.mean(e**2)))
    assert np.isclose(rmse(e, t, (1.0, 2.5)), np.sqrt((4 + 0 + 0) / 3))
    assert steady_state_errors(e, t, [(0.0, 1.0), (3.5, 5.0)]) == [0.0, 1.0]
