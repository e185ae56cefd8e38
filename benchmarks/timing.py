"""Timing shared by the benchmarks: every side timed the same way.

Each repetition runs every side once, in turn (interleaved, so that a burst of load on a shared
machine hits all sides alike); every side gets the same number of repetitions and is reported by
the same statistic (min / median / max).  The time is the CPU time of this process
(``time.process_time``; every side is single-threaded, BLAS pinned to one thread), so that time the
machine gives to other processes is not counted; the median wall time is printed beside it.
Ratios are per repetition (peer time over ours in the same round), reported as the min-max range
and the ratio of medians.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Side:
    """One contender: a name and a callable doing the whole work once (its return is kept)."""

    name: str
    run: Callable[[], object]
    times: list[float] = field(default_factory=list)
    wall: list[float] = field(default_factory=list)
    result: object = None

    @property
    def stats(self) -> tuple[float, float, float]:
        t = np.array(self.times)
        return float(t.min()), float(np.median(t)), float(t.max())


def interleaved(sides: list[Side], repeats: int, warmup: bool = True) -> list[Side]:
    """Run each side ``repeats`` times, one of each per round (a warm-up round first, untimed)."""
    if warmup:
        for s in sides:
            s.result = s.run()
    for _ in range(repeats):
        for s in sides:
            w0, t0 = time.perf_counter(), time.process_time()
            s.result = s.run()
            s.times.append(time.process_time() - t0)
            s.wall.append(time.perf_counter() - w0)
    return sides


def fmt_time(seconds: float) -> str:
    """Seconds in the unit that keeps three or four significant digits."""
    for unit, scale in (("s", 1.0), ("ms", 1e3), ("us", 1e6)):
        if seconds >= 1.0 / scale:
            return f"{seconds * scale:.4g} {unit}"
    return f"{seconds * 1e9:.4g} ns"


def line(side: Side, per: int | None = None, per_unit: str = "step") -> str:
    """``name: min / median / max`` CPU time, median wall time (and the median per step)."""
    lo, med, hi = side.stats
    text = (
        f"  {side.name:<52s} min {fmt_time(lo):>10s}  median {fmt_time(med):>10s}  max {fmt_time(hi):>10s}"
        f"  (wall {fmt_time(float(np.median(side.wall))):>10s})"
    )
    if per:
        text += f"   ({fmt_time(med / per)} per {per_unit})"
    return text


def ratio_line(peer: Side, ours: Side, label: str | None = None) -> str:
    """Peer over ours: per-round min-max range and the ratio of medians."""
    r = np.array(peer.times) / np.array(ours.times)
    med = peer.stats[1] / ours.stats[1]
    return f"  {label or peer.name:<52s} {r.min():10.4g} - {r.max():<10.4g} x  (medians: {med:.4g} x)"
