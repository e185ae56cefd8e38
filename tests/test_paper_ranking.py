"""The paper's ranking on both design models, the integrating model's derivation, and whether the DSMC slides."""

import numpy as np
import pytest

from ehatrack.design.api import DesignParams, design
from ehatrack.design.sliding import band_occupancy, reachable_band, reaching_disturbance, sliding_analysis
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.model.integrating import integrating_model, near_unit_pole
from ehatrack.study.paper_ranking import two_cycle_floor
from ehatrack.study.reproduce import reproduce


@pytest.fixture(scope="module")
def rep():
    return reproduce(progress=False, identification=False)


def test_integrating_model_moves_only_the_near_unit_pole():
    eq10 = paper_model()
    im = integrating_model(eq10)
    assert im is not None and im.moved_pole == pytest.approx(1.0018, abs=1e-4)
    poles = np.sort(im.model.poles().real)
    assert poles[-1] == 1.0 or abs(poles[-1] - 1.0) < 1e-12
    assert np.allclose(np.sort(poles[:-1]), np.sort(eq10.poles().real)[:-1], atol=1e-12)
    assert np.array_equal(im.model.num, eq10.num)
    # velocity gain: the ramp slope of the integrating model's step response, by simulation
    y, u = np.zeros(4000), np.ones(4000)
    b, a = im.model.num, im.model.den
    n = len(a) - 1
    for k in range(n, y.size):
        y[k] = -sum(a[i] * y[k - i] for i in range(1, n + 1)) + sum(b[i - (n - len(b) + 1)] * u[k - i]
                                                                    for i in range(n - len(b) + 1, n + 1))  # fmt: skip
    assert (y[-1] - y[-2]) / im.model.ts == pytest.approx(im.velocity_gain, rel=1e-9)
    assert im.rest_command_per_mm == pytest.approx(-0.0063, abs=1e-4)
    assert "moved to exactly 1" in im.derivation()
    # a model without a near-unit pole, or with one exactly at 1, is left alone
    assert integrating_model(DiscreteModel([1.0], [1.0, -0.9], 0.005)) is None
    assert integrating_model(im.model) is None
    assert near_unit_pole(DiscreteModel([1.0], [1.0, -0.995], 0.005)) == pytest.approx(0.995)


def test_the_integrating_design_reproduces_the_papers_dsmc_over_lqr_on_the_twin(rep):
    r = rep.ranking
    assert r is not None and [c.key for c in r.cases] == ["as-given", "integrating"]
    given, integ = r.case("as-given").metrics, r.case("integrating").metrics
    # the paper's order of DSMC and LQR on the integrating design, the reverse on eq. (10) as printed
    assert integ["DSMC"]["rmse"] < integ["LQR"]["rmse"]
    assert integ["DSMC"]["rmse_true"] < integ["LQR"]["rmse_true"]
    assert given["DSMC"]["rmse"] > given["LQR"]["rmse"]
    # DESIGN.md §4: DSMC 0.0589 and LQR 0.2263 mm on the integrating design
    assert integ["DSMC"]["rmse"] == pytest.approx(0.0589, abs=0.003)
    assert integ["LQR"]["rmse"] == pytest.approx(0.2263, abs=0.005)
    claim = next(c for c in r.claims if c["claim"] == "DSMC tracks better than LQR")
    assert claim["integrating"]["holds"] and not claim["as-given"]["holds"]
    # the reasons, as numbers: a set-point slope on eq. (10), none on the integrating design; LQR's offset
    f = r.facts
    assert f["as-given"]["DSMC"]["sse_slope_mm_per_100mm"] == pytest.approx(0.775, abs=0.03)
    assert abs(f["integrating"]["DSMC"]["sse_slope_mm_per_100mm"]) < 0.05
    assert f["integrating"]["LQR"]["mean_sse_mm"] == pytest.approx(-0.236, abs=0.02)
    assert abs(f["integrating"]["DSMC"]["mean_sse_mm"]) < 0.1 * abs(f["integrating"]["LQR"]["mean_sse_mm"])
    assert f["as-given"]["DSMC"]["two_cycle_floor_mm"] == pytest.approx(0.2329, abs=5e-4)
    assert r.verdict.startswith(
        "The paper's central claim, DSMC over LQR, survives on eq. (10) with its integrator at 1 "
        "and not on eq. (10) as printed. "
    )
    assert (
        "DSMC tracks better than LQR? No on eq. (10) as printed (DSMC 0.4955 vs LQR 0.3707 mm), "
        "yes on eq. (10) with its integrator at 1 (DSMC 0.0589 vs LQR 0.2263 mm)."
    ) in r.verdict


def test_two_cycle_floor_against_a_run_on_eq10_itself():
    """|T(-1)| K_sw from the design against the RMSE of the DSMC's own run on the linear eq. (10), noise-free."""
    from ehatrack.experiment.plant_config import PlantConfig, build_plant
    from ehatrack.experiment.trajectory import point_to_point
    from ehatrack.runtime.simulate import simulate

    spec = design(None, "dsmc", DesignParams(), "DSMC")
    _, floor = two_cycle_floor(spec)
    traj = point_to_point([50.0], start=50.0, duration=6.0, transition=1.0, ts=0.005)
    res = simulate(spec, build_plant(PlantConfig(kind="linear", deadband=0.0, noise_std=0.0, quant=0.0)), traj.r,
                   y0=50.0)  # fmt: skip
    e = (res.r - res.y)[res.time > 3.0]
    assert np.sqrt(np.mean((e - e.mean()) ** 2)) == pytest.approx(floor, rel=0.02)


def test_band_entry_fraction_against_a_hand_count():
    s = np.array([0.5, -1.2, 0.99, 1.0, -1.0, 2.0, -0.1, 1.01, 0.0, -3.0])
    # inside |s| <= 1: 0.5, 0.99, 1.0, -1.0, -0.1, 0.0 -> 6 of 10
    assert band_occupancy(s, 1.0) == 0.6
    t = np.arange(10) * 0.005
    # samples 2..6 (t in [0.01, 0.035)): 0.99, 1.0, -1.0, 2.0, -0.1 -> 4 of 5
    assert band_occupancy(s, 1.0, t, (0.01, 0.035)) == 0.8


def test_reachable_band_and_the_reaching_law_on_its_own():
    """Iterate s(k+1) = lam s - rho Ts sign(s) + d with |d| <= D: s ends inside reachable_band; D = 0: the two-cycle."""
    rng = np.random.default_rng(3)
    lam, rho_ts = 0.265, 1.0
    for d_max in (0.0, 0.3, 2.5):
        s, seen = 5.0, []
        for k in range(20000):
            s = lam * s - rho_ts * np.sign(s) + rng.uniform(-d_max, d_max)
            if k > 100:
                seen.append(abs(s))
        band = reachable_band(rho_ts, lam, d_max)
        assert max(seen) <= band + 1e-12
        if d_max == 0.0:
            assert min(seen) == pytest.approx(rho_ts / (1 + lam)) and max(seen) == pytest.approx(rho_ts / (1 + lam))
        else:
            assert max(seen) > rho_ts  # the disturbance takes s beyond the designed band


def test_the_design_says_whether_it_slides_and_the_run_counts_the_band(rep):
    spec = rep.specs["DSMC"]
    a = sliding_analysis(spec, 0.2, max_position_mm=100.0)
    assert a.design_band == pytest.approx(1.0) and a.slides and a.band == pytest.approx(1.0 + a.disturbance)
    assert "slides" in a.describe()
    # more uncertainty than rho Ts: the switching cannot hold s
    big = sliding_analysis(spec, 5.0)
    assert not big.slides and "not reachable" in big.describe()
    # a boundary layer wider than the band s reaches: a linear law
    wide = design(None, "dsmc", DesignParams(switching="boundary", boundary=10.0), "DSMC-BL")
    w = sliding_analysis(wide, 0.2)
    assert w.linear and "linear state feedback" in w.describe()
    # the run: the reaching-law disturbance measured on the log, and the fractions in the report's numbers
    sl = rep.sliding["DSMC"]
    res = rep.experiment.runs["DSMC"]
    assert sl["run"]["inside_design_band"] == band_occupancy(res.s, a.design_band, res.time, res_window(rep))
    d = reaching_disturbance(res.s, spec)
    assert d.size == res.s.size - 1 and np.all(np.isfinite(d))


def res_window(rep):
    return tuple(rep.experiment.metrics["DSMC"]["rmse_window"])


def test_held_band_of_each_law_against_iterating_it():
    """Inside a boundary layer the law is linear: s ends within D / (1 - |lam - rho Ts/phi|); sign: reachable_band."""
    from ehatrack.design.sliding import held_band

    rng = np.random.default_rng(5)
    lam, rho_ts, phi, d_max = 0.265, 1.0, 10.0, 0.2
    s, seen = 0.05, []
    for _ in range(20000):
        s = lam * s - rho_ts * np.clip(s / phi, -1, 1) + rng.uniform(-d_max, d_max)
        seen.append(abs(s))
    band = held_band("boundary", rho_ts, lam, d_max, phi)
    assert band == pytest.approx(d_max / (1 - abs(lam - rho_ts / phi)))
    assert max(seen[100:]) <= band and max(seen[100:]) > 0.8 * band
    assert held_band("sign", rho_ts, lam, d_max) == reachable_band(rho_ts, lam, d_max)
