"""The paper's ranking on two design models, and why they differ: the first screen of ``reproduce``.

The paper ranks DSMC-2DOF < LQR-2DOF < PID by RMSE (Table III).  Whether a
twin or a bench agrees depends first on the design model: eq. (10) as printed
has its integrator at 1.0018, the physically consistent model has it at 1
(:mod:`ehatrack.model.integrating`).  :func:`compare_designs` takes the runs of
the same controllers designed on each, on the same plant and trajectory, and
returns both rankings, the paper's pairwise claims checked on each, and the
reasons computed from the runs and the designs:

* the steady-state error slope against the set point (the near-unit pole's
  command at rest, turned into a position error on an integrating plant);
* the constant offset a proportional law keeps against dead band and friction,
  and how much of it the DSMC's switching removes;
* on eq. (10) itself, the DSMC's two-cycle floor ``|T(-1)| K_sw``: the switching
  term at the Nyquist rate through the closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehatrack.model.discrete import DiscreteModel

__all__ = ["DesignCase", "PaperRanking", "compare_designs", "PAPER_ORDER", "two_cycle_floor", "sse_trend"]

#: The paper's order by RMSE, best first (Table III).
PAPER_ORDER = ("DSMC", "LQR", "PID")


@dataclass
class DesignCase:
    """The controllers designed on one model, run on the plant.

    Attributes
    ----------
    key : str
        ``"as-given"`` or ``"integrating"``.
    label : str
        For people: ``"eq. (10) as printed"``.
    model : DiscreteModel
        The design model.
    metrics : dict
        Controller -> :func:`~ehatrack.experiment.metrics.tracking_metrics`.
    specs : dict
        Controller -> ControllerSpec.
    points : list of float
        The trajectory's set points, mm (for the steady-state error trend).
    """

    key: str
    label: str
    model: DiscreteModel
    metrics: dict
    specs: dict
    points: list

    def ranking(self) -> list[str]:
        """Controllers that tracked (quality ok), best measured RMSE first."""
        ok = [n for n, m in self.metrics.items() if m["quality"] == "ok"]
        return sorted(ok, key=lambda n: self.metrics[n]["rmse"])


def sse_trend(sse, points) -> tuple[float, float]:
    """Least-squares line through the steady-state errors: ``(slope in mm per 100 mm, offset at 0 mm)``."""
    sse = np.asarray(sse, dtype=float)
    pts = np.asarray(points, dtype=float)
    sel = np.isfinite(sse)
    if np.count_nonzero(sel) < 2 or np.ptp(pts[sel]) == 0:
        return float("nan"), float("nan")
    slope, offset = np.polyfit(pts[sel], sse[sel], 1)
    return float(100.0 * slope), float(offset)


def two_cycle_floor(spec) -> tuple[float, float]:
    """``(|T(-1)|, |T(-1)| K_sw)`` of a DSMC spec: the two-cycle ripple floor on its own design model, mm.

    With sign switching the reaching law settles into ``s = +-rho Ts/(2 - q Ts)``
    and the switching term alternates ``+-K_sw`` at the Nyquist rate; the loop
    ``T(z) = Psi (zI - Phi_cl)^-1 Gamma`` passes it with gain ``|T(-1)|``.
    """
    model = spec.model
    phi, gamma, psi = model.canonical()
    a_cl = phi - np.outer(gamma, spec.k)
    n = phi.shape[0]
    t = complex(psi @ np.linalg.solve(-np.eye(n) - a_cl, gamma))
    return abs(t), abs(t) * float(spec.k_sw)


@dataclass
class PaperRanking:
    """Both rankings, the paper's claims on each, the reasons, and the verdict in words.

    Attributes
    ----------
    cases : list of DesignCase
        As given first, then integrating (when the model has a near-unit pole).
    primary : str
        Key of the case that Tables II-III and the figures show.
    derivation : str
        How the integrating model was derived ("" without one).
    claims : list of dict
        ``{claim, better, worse, <case key>: {holds, better_rmse, worse_rmse}}``.
    reasons : list of str
        Plain sentences with the numbers.
    verdict : str
        Which ranking each design gives and which one the paper's claim survives
        (starts with :attr:`headline`).
    facts : dict
        The numbers behind the reasons (JSON).
    """

    cases: list
    primary: str
    derivation: str
    claims: list = field(default_factory=list)
    reasons: list = field(default_factory=list)
    verdict: str = ""
    facts: dict = field(default_factory=dict)
    #: The verdict's first sentence: the paper's central claim, DSMC over LQR, on each design model.
    headline: str = ""

    def case(self, key: str) -> DesignCase | None:
        """The case named ``key``, or None."""
        return next((c for c in self.cases if c.key == key), None)

    def table(self) -> tuple[list[str], list[list[str]]]:
        """Both rankings: per design model, its controllers best first (rank, RMSE measured / true, max |SSE|)."""
        header = ["Design model", "Rank", "Controller", "RMSE measured (mm)", "RMSE true (mm)", "max |SSE| (mm)"]
        rows = []
        for c in self.cases:
            rank = c.ranking()
            failed = [n for n in c.metrics if n not in rank]
            for n in rank + failed:
                m = c.metrics[n]
                sse = np.abs(np.asarray(m["sse"], dtype=float))
                rows.append(
                    [
                        c.label,
                        str(rank.index(n) + 1) if n in rank else m["quality"],
                        n if n in PAPER_ORDER else f"{n} (ext.)",
                        f"{m['rmse']:.4f}",
                        f"{m['rmse_true']:.4f}",
                        f"{np.nanmax(sse):.4f}" if np.any(np.isfinite(sse)) else "-",
                    ]
                )
        return header, rows

    def to_dict(self) -> dict:
        """Plain numbers for JSON."""
        return {
            "primary": self.primary,
            "derivation": self.derivation,
            "cases": [
                {
                    "key": c.key,
                    "label": c.label,
                    "model": {"name": c.model.name, "num": c.model.num.tolist(), "den": c.model.den.tolist()},
                    "ranking": c.ranking(),
                    "results": {
                        n: {
                            k: m[k]
                            for k in (
                                "rmse",
                                "rmse_true",
                                "max_error",
                                "max_error_true",
                                "sse",
                                "control_tv",
                                "quality",
                            )
                        }
                        for n, m in c.metrics.items()
                    },
                }
                for c in self.cases
            ],
            "claims": self.claims,
            "reasons": self.reasons,
            "headline": self.headline,
            "verdict": self.verdict,
            "facts": self.facts,
        }


def _signed(x: float, digits: int = 3) -> str:
    """``+0.775``; a value that rounds to zero reads ``0.000``, not ``-0.000``."""
    text = f"{x:+.{digits}f}"
    return text[1:] if float(text) == 0 else text


def _order_text(case: DesignCase) -> str:
    rank = [n for n in case.ranking() if n in PAPER_ORDER]
    return " < ".join(f"{n} {case.metrics[n]['rmse']:.4f}" for n in rank)


def compare_designs(cases: list[DesignCase], primary: str, derivation: str = "") -> PaperRanking:
    """Rankings, the paper's claims and the reasons, from runs of the same controllers on each design model.

    Parameters
    ----------
    cases : list of DesignCase
        One per design model (same plant, trajectory and noise seed).
    primary : str
        Key of the case Tables II-III show.
    derivation : str
        How the integrating model was derived.
    """
    out = PaperRanking(cases, primary, derivation)
    for i, better in enumerate(PAPER_ORDER):
        for worse in PAPER_ORDER[i + 1 :]:
            item: dict = {"claim": f"{better} tracks better than {worse}", "better": better, "worse": worse}
            for c in cases:
                mb, mw = c.metrics.get(better), c.metrics.get(worse)
                if mb is None or mw is None:
                    continue
                holds = mb["quality"] == "ok" and (mw["quality"] != "ok" or mb["rmse"] < mw["rmse"])
                item[c.key] = {"holds": bool(holds), "better_rmse": mb["rmse"], "worse_rmse": mw["rmse"]}
            out.claims.append(item)
    facts: dict = {}
    for c in cases:
        f = facts[c.key] = {}
        for n in ("DSMC", "LQR"):
            if n in c.metrics:
                slope, offset = sse_trend(c.metrics[n]["sse"], c.points)
                f[n] = {"sse_slope_mm_per_100mm": slope, "sse_offset_mm": offset,
                        "mean_sse_mm": float(np.nanmean(c.metrics[n]["sse"]))}  # fmt: skip
        if "DSMC" in c.specs and c.specs["DSMC"].switching == "sign":
            t_m1, floor = two_cycle_floor(c.specs["DSMC"])
            f["DSMC"]["abs_T_minus_1"] = t_m1
            f["DSMC"]["two_cycle_floor_mm"] = floor
            f["DSMC"]["k_sw_v"] = float(c.specs["DSMC"].k_sw)
    out.facts = facts
    out.reasons = _reasons(cases, facts)
    out.headline, out.verdict = _verdict(out)
    return out


def _reasons(cases: list[DesignCase], facts: dict) -> list[str]:
    given = cases[0]
    integ = cases[1] if len(cases) > 1 else None
    out = []
    fg = facts[given.key]
    if "DSMC" in fg and "LQR" in fg:
        line = (
            f"Designed on {given.label}, the steady-state errors of DSMC and LQR grow with the set point "
            f"({_signed(fg['DSMC']['sse_slope_mm_per_100mm'])} and "
            f"{_signed(fg['LQR']['sse_slope_mm_per_100mm'])} mm per 100 mm)"
        )
        if integ is not None:
            fi = facts[integ.key]
            line += (
                f": the model's pole near 1 asks for a command at rest that grows with the position, which an "
                f"integrating plant turns into a position error. Designed on {integ.label}, the slopes are "
                f"{_signed(fi['DSMC']['sse_slope_mm_per_100mm'])} and "
                f"{_signed(fi['LQR']['sse_slope_mm_per_100mm'])} mm per 100 mm."
            )
        else:
            line += "."
        out.append(line)
    if integ is not None:
        fi = facts[integ.key]
        if "DSMC" in fi and "LQR" in fi:
            out.append(
                f"On {integ.label}, LQR keeps a constant offset (mean steady-state error "
                f"{fi['LQR']['mean_sse_mm']:+.4f} mm): a proportional law has no integral action against the "
                "valve's dead band and the friction. The DSMC's switching term pushes s back to zero whatever the "
                f"offset, and its mean steady-state error is {fi['DSMC']['mean_sse_mm']:+.4f} mm: that is the "
                "paper's reason for DSMC over LQR."
            )
    for c in cases:
        f = facts[c.key].get("DSMC", {})
        if "two_cycle_floor_mm" in f:
            out.append(
                f"On {c.model.name} itself (the linear plant), the DSMC designed on {c.label} settles into a "
                "two-cycle: "
                f"its switching term +-K_sw = +-{f['k_sw_v']:.3g} V at the Nyquist rate passes the loop with "
                f"|T(-1)| = {f['abs_T_minus_1']:.4f} mm/V, an RMSE floor of {f['two_cycle_floor_mm']:.4f} mm (the "
                "paper's DSMC: 0.2224 mm). On a bench the valve's own dynamics filter it."
            )
            break
    return out


def _verdict(r: PaperRanking) -> tuple[str, str]:
    keyed = {c.key: c for c in r.cases}

    def nums(item, k) -> str:
        v = item[k]
        return f"{item['better']} {v['better_rmse']:.4f} vs {item['worse']} {v['worse_rmse']:.4f} mm"

    claims = []
    for item in r.claims:
        holds = [k for k in keyed if item.get(k, {}).get("holds")]
        said = ", ".join(
            f"{'yes' if k in holds else 'no'} on {keyed[k].label} ({nums(item, k)})" for k in keyed if k in item
        )
        claims.append(f"{item['claim']}? {said[0].upper()}{said[1:]}.")
    parts = [f"designed on {c.label}: {_order_text(c)} mm" for c in r.cases]
    main = r.claims[0] if r.claims else {}
    on = [keyed[k].label for k in keyed if main.get(k, {}).get("holds")]
    off = [keyed[k].label for k in keyed if k in main and not main[k]["holds"]]
    head = (
        "The paper's central claim, DSMC over LQR, "
        + (f"survives on {' and '.join(on)}" if on else "survives on no design model")
        + (f" and not on {' and '.join(off)}." if on and off else ".")
    )
    return head, (
        head
        + " "
        + " ".join(claims)
        + " Ranking by measured RMSE, "
        + "; ".join(parts)
        + ". The paper's bench: DSMC 0.2224 < LQR 0.4495 < PID 0.6596 mm."
    )
