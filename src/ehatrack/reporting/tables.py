"""Tables for the terminal (aligned by rich, whatever their content) and for markdown.

One set of rows -- a header and rows of cells, each cell a string or a number --
is rendered three ways: :func:`format_table` for the console,
:func:`markdown_table` for ``report.md`` and
:meth:`ehatrack.reporting.html.HtmlReport.table` for ``report.html``.

rich measures every cell (wide characters included) and, on a terminal narrower
than the table, wraps cells inside their column instead of letting them run into
the next one: text between words, numbers not at all (their headers wrap).
Off a terminal (a pipe, a file) the table keeps its natural width
so that lines stay whole for grep and diff.

Example
-------
>>> from ehatrack.reporting.tables import format_table, markdown_table
>>> print(format_table(["Controller", "RMSE (mm)"], [["DSMC", 0.2224], ["LQR", 0.4495]], title="Table III"))
Table III
Controller   RMSE (mm)
──────────────────────
DSMC            0.2224
LQR             0.4495
>>> print(markdown_table(["a", "b|c"], [[1, "x"]]))
| a | b\\|c |
|---|---|
| 1 | x |
"""

from __future__ import annotations

import io
import math
import re
import shutil
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["format_table", "markdown_table", "cell_text", "is_numeric", "column_alignments"]

#: A word longer than this (a path, a long name) may be folded in a narrow column; shorter ones never are.
_LONGEST_WORD = 24
_NUMBER = re.compile(r"^[+-−]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?( ?%| ?[a-zA-Zµ/°]+)?$")


def cell_text(value, digits: int = 4) -> str:
    """A cell as text: floats with ``digits`` decimals, None and NaN as ``-``.

    A float too small for ``digits`` decimals (``2e-13`` with 4) keeps three
    significant digits in exponent form rather than reading ``0.0000``.
    """
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        if value != 0.0 and abs(value) < 0.5 * 10.0**-digits:
            return f"{value:.3g}"
        return f"{value:.{digits}f}"
    return str(value)


def is_numeric(text: str) -> bool:
    """Whether a cell reads as a number (optionally with a unit): such columns are right-aligned."""
    return bool(_NUMBER.match(text.strip()))


def column_alignments(header: Sequence[str], rows: Sequence[Sequence[str]], align=None) -> list[str]:
    """Per-column alignment: ``align`` if given, else "right" for columns whose cells all read as numbers."""
    if align is not None:
        out = list(align)
        if len(out) != len(header):
            raise ValueError(f"align has {len(out)} entries for {len(header)} columns")
        return out
    out = []
    for j in range(len(header)):
        cells = [r[j] for r in rows if j < len(r) and r[j] not in ("", "-")]
        out.append("right" if cells and all(is_numeric(c) for c in cells) else "left")
    return out


def format_table(
    header: Sequence[str],
    rows: Sequence[Sequence],
    title: str | None = None,
    align: Sequence[str] | None = None,
    width: int | None = None,
    digits: int = 4,
) -> str:
    """The table as aligned plain text (no colour codes), for the console.

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : sequence of sequences
        Cells: strings or numbers (floats get ``digits`` decimals).
    title : str, optional
        Printed above the table.
    align : sequence of {"left", "right", "center"}, optional
        Per column; by default numeric columns are right-aligned.
    width : int, optional
        Total width, characters.  Default: the terminal's width when stdout is a
        terminal (cells wrap inside their column), else the table's natural width.
    digits : int
        Decimals of float cells.
    """
    from rich import box
    from rich.console import Console
    from rich.table import Table

    text_rows = [[cell_text(c, digits) for c in row] for row in rows]
    aligns = column_alignments(header, text_rows, align)
    if width is None:
        width = shutil.get_terminal_size().columns if _isatty(sys.stdout) else 10_000
    widths = _column_widths([str(h) for h in header], text_rows, aligns, width)
    table = Table(title=title, box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, title_justify="left")
    for h, a, w in zip(header, aligns, widths, strict=True):
        justify: Any = a  # one of rich's justify words
        table.add_column(str(h), justify=justify, width=w, overflow="fold")
    for row in text_rows:
        table.add_row(*row)
    buf = io.StringIO()
    total = sum(widths) + _GAP * (len(widths) - 1)
    Console(file=buf, width=max(total, 1), color_system=None, force_terminal=False, highlight=False).print(table)
    return "\n".join(line.rstrip() for line in buf.getvalue().rstrip("\n").splitlines())


#: Characters between two columns (a space of padding each side of the blank rule).
_GAP = 3


def _column_widths(header: list[str], rows: list[list[str]], aligns: list[str], width: int) -> list[int]:
    """Each column's width: its natural one when the table fits ``width``, else shrunk towards its minimum.

    A column's minimum is its longest word (headers included, at most
    :data:`_LONGEST_WORD`) and, for a numeric column, its widest number: text
    wraps between words and numbers not at all.  Below the sum of the minimums
    the table keeps them and a narrow terminal wraps its lines.
    """
    n = len(header)
    cells = [[r[j] for r in rows if j < len(r)] for j in range(n)]
    natural = [
        max((len(line) for c in (header[j], *cells[j]) for line in c.splitlines() or [""]), default=1) for j in range(n)
    ]
    least = []
    for j in range(n):
        words = [len(w) for c in (header[j], *([] if aligns[j] == "right" else cells[j])) for w in c.split()]
        m = min(max(words, default=1), _LONGEST_WORD)
        if aligns[j] == "right":
            m = max(m, max((len(c) for c in cells[j]), default=1))
        least.append(min(max(m, 1), max(natural[j], 1)))
    room = width - _GAP * (n - 1)
    if sum(natural) <= room or sum(least) >= room:
        return natural if sum(natural) <= room else least
    spare = room - sum(least)
    give = [nat - lo for nat, lo in zip(natural, least, strict=True)]
    out = [lo + spare * g // sum(give) for lo, g in zip(least, give, strict=True)]
    for j in sorted(range(n), key=lambda j: give[j] - (out[j] - least[j]), reverse=True)[: room - sum(out)]:
        out[j] += 1  # the rounding's leftovers to the columns that lost most
    return out


def markdown_table(header: Sequence[str], rows: Sequence[Sequence], digits: int = 4) -> str:
    """The table as GitHub markdown (pipes in cells escaped).

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : sequence of sequences
        Cells: strings or numbers.
    digits : int
        Decimals of float cells.
    """

    def esc(c) -> str:
        return cell_text(c, digits).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(esc(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
