"""Figure style and saving shared by every report (reproduce, studies, twin, real time)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["COLORS", "save_figure"]

#: One colour per controller, the same in every figure.
COLORS = {"DSMC": "tab:red", "LQR": "tab:blue", "PID": "tab:green", "DSMC+DOB": "tab:purple", "LQR+DOB": "tab:cyan"}


def save_figure(fig, path: Path) -> Path:
    """Lay out, write as PNG and close a matplotlib figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
