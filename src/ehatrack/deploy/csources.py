"""Where the C runtime's sources are, and which of them each deployment needs.

The lists are globs over the source folders, so that a new control block in
``csrc/src/control/`` comes along into the firmware export, the emulated bench and the
controller FMU without being named anywhere.
"""

from __future__ import annotations

import shutil
from functools import lru_cache
from pathlib import Path

from ehatrack.errors import EhatrackError

__all__ = ["csrc_dir", "CHAIN", "LINEAR_PLANT", "TWIN_PLANT", "files", "copy_tree"]

#: The controller chain (observer, feedforward, state feedback, PID, safety and the controller
#: that wires them) with the headers it includes: what a firmware project compiles.
CHAIN = (
    "src/control/*.c",
    "src/common/common.c",
    "include/eha/common.h",
    "include/eha/control/*.h",
    "src/common/internal.h",
    "src/control/*.h",
)
#: The discrete linear plant (eq. 10 with dead band, saturation, sensor noise) and its RNG.
LINEAR_PLANT = (
    "src/plant/linear.c",
    "src/plant/kernels.h",
    "src/common/rng.c",
    "include/eha/plant/linear.h",
    "include/eha/plant/plant.h",
    "include/eha/rng.h",
)
#: The nonlinear twin of the bench.
TWIN_PLANT = (
    "src/plant/twin.c",
    "src/plant/twin_kernels.h",
    "src/common/rng.c",
    "include/eha/plant/twin.h",
    "include/eha/plant/plant.h",
    "include/eha/rng.h",
)


@lru_cache(maxsize=1)
def csrc_dir() -> Path:
    """The C runtime's source folder (``csrc/`` of a checkout, or the copy a package ships).

    Raises
    ------
    EhatrackError
        If neither is there (an installation without the C sources).
    """
    here = Path(__file__).resolve()
    for cand in (here.parents[1] / "_csrc", here.parents[3] / "csrc"):
        if (cand / "include" / "eha" / "common.h").is_file():
            return cand
    raise EhatrackError(
        "the C runtime's sources (csrc/) are not part of this installation: install ehatrack from its source tree"
    )


def files(groups) -> list[str]:
    """Paths relative to :func:`csrc_dir` matched by the globs of ``groups`` (each once, sorted).

    Parameters
    ----------
    groups : iterable of tuple of str
        Glob lists such as :data:`CHAIN`.
    """
    root = csrc_dir()
    found: set[str] = set()
    for group in groups:
        for pattern in group:
            hits = sorted(root.glob(pattern))
            if not hits:
                raise EhatrackError(f"the C sources lack {pattern}: the installation is incomplete")
            found.update(p.relative_to(root).as_posix() for p in hits)
    return sorted(found)


def copy_tree(groups, dest: Path) -> list[str]:
    """Copy the files of ``groups`` into ``dest`` keeping their layout; the relative paths."""
    root = csrc_dir()
    rel = files(groups)
    for r in rel:
        target = dest / r
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / r, target)
    return rel
