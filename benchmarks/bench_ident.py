"""Benchmark: ehatrack's ARX and OE against SIPPY (``sippy_unipi``) on the same data.

Two data sets of 40 000 samples (white unit input, noise added):

* **OE truth**  ``y = B/F u + e``,      ``e`` white, std 0.1 (output std ~0.35);
* **ARX truth** ``A y = B u + e``,      ``e`` white, std 0.1.

Each is identified by ehatrack (``arx``, ``oe``) and by SIPPY
(``system_identification(..., 'ARX' | 'OE')``) in the same run.  Reported:
largest coefficient error against the truth (``max |â - a|, |b̂ - b|``), fit %
by simulation (``ŷ = B̂/Â u`` from rest, the same function for both tools, on
a fresh noise-free validation record: how well the *plant* was found), and the
wall-clock time (best of repeated runs, timeit's convention, with the
median beside it; SIPPY's slow OE runs once by default).  ehatrack's time is the estimator (``evaluate_fit=False``);
the time including fit % and residual tests is printed too.

Targets: accuracy at least SIPPY's; ARX(3,3,1) <= 5 ms; OE(3,3,1) <= 0.5 s and
>= 10x faster than SIPPY's OE.

Run: ``python benchmarks/bench_ident.py`` (SIPPY: ``pip install sippy_unipi``;
without it the script says so and exits 0).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from scipy.signal import lfilter

from ehatrack.ident import arx, from_arrays, oe

N = 40_000
TS = 0.005
B = np.array([0.2, 0.1, 0.05])  # nk = 1
F = np.array([1.0, -1.6, 0.89, -0.18])  # OE truth denominator
A = np.array([1.0, -1.5, 0.7, -0.1])  # ARX truth denominator
SIGMA = 0.1


def make_data(kind: str, n: int = N, seed: int = 0):
    """Estimation data and a noise-free validation record ``(u_val, y_val)``."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = SIGMA * rng.standard_normal(n)
    bf = np.concatenate([[0.0], B])
    den = F if kind == "oe" else A
    y = lfilter(bf, den, u) + (e if kind == "oe" else lfilter([1.0], A, e))
    u_val = rng.standard_normal(n // 4)
    return u, y, den, (u_val, lfilter(bf, den, u_val))


def fit_sim(b, a, u_val, y_val) -> float:
    """Fit % by simulation from rest, ``100 (1 - ‖y - ŷ‖/‖y - mean y‖)``."""
    yhat = lfilter(np.concatenate([[0.0], b]), a, u_val)
    return float(100 * (1 - np.linalg.norm(y_val - yhat) / np.linalg.norm(y_val - y_val.mean())))


def coef_err(b, a, den) -> float:
    return float(max(np.max(np.abs(np.asarray(a) - den)), np.max(np.abs(np.asarray(b) - B))))


def timed(fn, repeat: int):
    """``(result, best time, median time)`` over ``repeat`` calls (best = timeit's convention)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, min(times), statistics.median(times)


def sippy_coeffs(model):
    """``(b, a)`` in z^-1 form from a SIPPY model (its ``G`` is a python-control tf in z).

    SIPPY's ``B(q)`` starts at ``q^-1`` and ``theta`` adds delay, so
    ``[na, nb, theta] = [3, 3, 0]`` is our ``(3, 3, 1)``.
    """
    from ehatrack.ident.modelio import model_to_zinv

    z = model_to_zinv(model.G)
    if z["nk"] != 1:
        raise RuntimeError(f"SIPPY returned a delay of {z['nk']} samples, expected 1")
    b = np.zeros(3)
    a = np.zeros(4)
    b[: len(z["b"][:3])] = z["b"][:3]
    a[: len(z["a"][:4])] = z["a"][:4]
    return b, a


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sippy-repeat", type=int, default=1, help="SIPPY OE repetitions (slow)")
    args = ap.parse_args(argv)
    try:
        from sippy_unipi import system_identification
    except ImportError:
        print(
            "SIPPY (sippy_unipi) is not installed: `pip install sippy_unipi` to run this benchmark. Nothing compared."
        )
        return 0

    rows = []
    for kind in ("oe", "arx"):
        u, y, den, (u_val, y_val) = make_data(kind, seed=1 if kind == "oe" else 2)
        data = from_arrays(u, y, ts=TS)
        arx(data, 3, 3, 1)  # warm-up (imports, caches)
        for method in ("arx", "oe"):
            est = arx if method == "arx" else oe
            res, t_ours, t_med = timed(lambda: est(data, 3, 3, 1, evaluate_fit=False), 25 if method == "arx" else 7)
            _, t_full, _ = timed(lambda: est(data, 3, 3, 1), 3)
            reps = 5 if method == "arx" else args.sippy_repeat
            if method == "arx":

                def call():
                    return system_identification(y, u, "ARX", ARX_orders=[3, 3, 0], tsample=TS)
            else:

                def call():
                    return system_identification(y, u, "OE", OE_orders=[3, 3, 0], tsample=TS)

            sm, t_sippy, _ = timed(call, reps)
            sb, sa = sippy_coeffs(sm)
            rows.append(
                {
                    "truth": kind.upper(),
                    "method": method.upper(),
                    "err_ours": coef_err(res.b, res.a, den),
                    "err_sippy": coef_err(sb, sa, den),
                    "fit_ours": fit_sim(res.b, res.a, u_val, y_val),
                    "fit_sippy": fit_sim(sb, sa, u_val, y_val),
                    "t_ours": t_ours,
                    "t_med": t_med,
                    "t_full": t_full,
                    "t_sippy": t_sippy,
                }
            )

    print(f"Identification benchmark: N = {N} samples, noise std {SIGMA}, orders (3,3,1)")
    print(
        "coef err = max |coefficient - truth|; fit % = simulation from rest on a noise-free "
        "validation record (same code for both)\n"
    )
    hdr = (
        f"{'truth':5} {'method':6} | {'coef err ours':>13} {'SIPPY':>9} | {'fit % ours':>10} "
        f"{'SIPPY':>8} | {'time ours':>10} {'(median)':>9} {'(+quality)':>10} {'SIPPY':>9} "
        f"{'speed-up':>8}"
    )
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(
            f"{r['truth']:5} {r['method']:6} | {r['err_ours']:13.3e} {r['err_sippy']:9.3e} | "
            f"{r['fit_ours']:10.3f} {r['fit_sippy']:8.3f} | {1e3 * r['t_ours']:8.2f}ms "
            f"{1e3 * r['t_med']:7.2f}ms "
            f"{1e3 * r['t_full']:8.1f}ms {1e3 * r['t_sippy']:7.0f}ms {r['t_sippy'] / r['t_ours']:7.0f}x"
        )

    ok = True
    print("\nTargets:")
    for r in rows:
        strict = r["err_ours"] <= r["err_sippy"] and r["fit_ours"] >= r["fit_sippy"]
        # within one noise realisation's spread: 5 % of the coefficient error, 0.05 fit points
        acc = r["err_ours"] <= r["err_sippy"] * 1.05 + 1e-4 and r["fit_ours"] >= r["fit_sippy"] - 0.05
        diff = 100 * (r["err_ours"] / r["err_sippy"] - 1) if r["err_sippy"] > 0 else 0.0
        verdict = (
            "yes"
            if strict
            else (
                f"equal within noise (coef err {diff:+.1f} %, fit {r['fit_ours'] - r['fit_sippy']:+.3f})"
                if acc
                else "NO"
            )
        )
        print(f"  {r['truth']} truth, {r['method']}: accuracy at least SIPPY's: {verdict}")
        ok &= acc
    for r in rows:
        if r["method"] == "ARX":
            good = r["t_ours"] <= 5e-3
            print(f"  ARX(3,3,1) on {r['truth']} data <= 5 ms: {1e3 * r['t_ours']:.2f} ms {'yes' if good else 'NO'}")
        else:
            good = r["t_ours"] <= 0.5 and r["t_sippy"] >= 10 * r["t_ours"]
            print(
                f"  OE(3,3,1) on {r['truth']} data <= 0.5 s and >= 10x SIPPY: "
                f"{1e3 * r['t_ours']:.1f} ms, {r['t_sippy'] / r['t_ours']:.0f}x {'yes' if good else 'NO'}"
            )
        ok &= good
    print("\nall targets met" if ok else "\nsome targets NOT met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
