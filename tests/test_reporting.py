"""The presentation helpers: progress, terminal and markdown tables, the HTML report writer."""

from __future__ import annotations

import doctest
import importlib
import io
import re

import pytest

from ehatrack.reporting.html import HtmlReport, inline_html
from ehatrack.reporting.progress import Progress, format_duration
from ehatrack.reporting.tables import format_table, is_numeric, markdown_table


@pytest.mark.parametrize(
    "mod",
    [
        "ehatrack.reporting.progress",
        "ehatrack.reporting.tables",
        "ehatrack.reporting.html",
        "ehatrack.reporting.figures",
    ],
)
def test_docstring_examples_run(mod):
    result = doctest.testmod(importlib.import_module(mod))
    assert result.attempted > 0 and result.failed == 0


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_plain_lines_first_periodic_last(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("ehatrack.reporting.progress.time.perf_counter", clock)
    log = io.StringIO()
    with Progress(10, "robustness", unit="run", stream=log, interval=5.0) as bar:
        for k in range(10):
            clock.t += 1.0
            bar.step(f"case {k}")
    lines = log.getvalue().splitlines()
    # the first unit, then one line per 5 s, then the last
    assert lines[0].startswith("robustness: 1/10 runs (10 %), case 0, 1.0 s elapsed, ~9.0 s left")
    assert [ln.split(":")[1].split()[0] for ln in lines] == ["1/10", "6/10", "10/10"]
    assert "left" not in lines[-1]
    # the rate, once, at the end of every line (a log shows what the bar shows)
    assert lines[0].endswith(", 1.00 runs/s") and lines[-1].endswith("10.0 s elapsed, 1.00 runs/s")
    assert all(ln.count("/s") == 1 for ln in lines)


def test_quiet_prints_nothing():
    log = io.StringIO()
    bar = Progress(3, "x", enabled=False, stream=log)
    for _ in range(3):
        bar.step()
    assert log.getvalue() == ""


def test_update_sets_amount_and_stops_at_total():
    log = io.StringIO()
    bar = Progress(200.0, "real time", unit="s", stream=log, interval=0.0)
    bar.update(50.0, "t = 50 s")
    bar.update(250.0)  # beyond the total: clipped, and the job ends
    bar.update(260.0)  # ignored after the end
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("real time: 50/200 s (25 %), t = 50 s")
    assert lines[1].startswith("real time: 200/200 s (100 %)") and len(lines) == 2


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_terminal_gets_a_live_bar():
    term = _Tty()
    with Progress(4, "variants", unit="run", stream=term) as bar:
        for k in range(4):
            bar.step(f"v{k}")
    out = term.getvalue()
    assert "\x1b[" in out  # drawn with terminal control codes, in place
    assert "variants" in out and "4/4" in out and "runs/s" in out
    assert "variants: " not in out  # not the plain lines


def _last_frame(term) -> str:
    import re

    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", term.getvalue())
    return [f for f in re.split(r"[\r\n]", text) if f.strip()][-1]


@pytest.mark.parametrize("width", [60, 80, 120])
def test_the_bar_shows_the_rate_once_with_time_left_and_never_wraps(monkeypatch, width):
    monkeypatch.setenv("COLUMNS", str(width))
    term = _Tty()
    with Progress(96, "a campaign with a long name", unit="run", stream=term) as bar:
        for k in range(96):
            bar.update(k + 1, "3 failed")
    text = term.getvalue()
    frames = [f for f in text.split("\r") if "runs/s" in f]
    assert frames and all(f.count("runs/s") == 1 for f in frames)
    last = _last_frame(term)
    assert "96/96" in last and "runs/s" in last and "left" in last, last
    assert len(last.rstrip()) <= width, last
    if width != 80:  # a narrow terminal drops the elapsed time first
        assert ("elapsed" in last) == (width > 80), last


def test_durations():
    assert format_duration(4.24) == "4.2 s"
    assert format_duration(75.3) == "1:15"
    assert format_duration(3725) == "1:02:05"
    assert format_duration(float("nan")) == "?"


def test_table_columns_align_whatever_the_content():
    rows = [
        ["DSMC", "K_smc (eq. 19)", "[0.6139, -0.4606, 0.0825] (from Table I C, q)", "[0.6141, -0.4608, 0.0825]"],
        ["PID", "µ-scale", "Ku 2.253 V/mm, Tu 33.2 ms -> 1.352, 0.407, 1.123", "-"],
    ]
    text = format_table(["Controller", "Parameter", "Paper", "ehatrack"], rows)
    lines = text.splitlines()
    # each column starts at the same character on every line
    starts = [ln.rindex(r[3]) for ln, r in zip(lines[2:], rows, strict=True)]
    assert len(set(starts)) == 1 and lines[0].index("ehatrack") == starts[0]


def test_table_wraps_inside_columns_when_narrow():
    long = "a very long entry that cannot fit in a narrow terminal at all"
    text = format_table(["name", "value"], [["x", long], ["y", "short"]], width=40)
    lines = text.splitlines()
    assert all(len(ln) <= 40 for ln in lines)
    col = lines[0].index("value")
    # the wrapped pieces stay in the value column, never under "name"
    for ln in lines[2:]:
        assert ln[:col].strip() in ("", "x", "y")
    assert "".join(ln[col:].strip() + " " for ln in lines[2:]).startswith("a very long entry")


def test_numbers_are_never_split_in_a_narrow_terminal():
    rows = [[f"{p}", *[f"{(-1) ** k * 0.1234 * k:+.4f}" for k in range(9)]] for p in (40, 60, 80)]
    text = format_table(["Point (mm)", *[f"controller {k} (mm)" for k in range(9)]], rows, width=80)
    cells = {c for ln in text.splitlines()[1:] for c in ln.split()}
    for row in rows:
        for c in row[1:]:
            assert c in text, f"{c} was split"
    assert "-0.1234" in cells and "+0.2468" in cells


def test_words_are_never_split_in_a_narrow_terminal():
    # a newcomer's 80-column terminal showed "ARMAX(3,3" over ",3,1)" in the identification tables
    rows = [
        ["ARMAX(3,3,1)", "OE(3,3,1)", "BJ(3,2,2,3,1)", 94.5, 95.2, 93.1],
        ["paper (MATLAB)", "-", "-", 95.48, "-", "-"],
    ]
    header = ["estimate", "closed-loop OE", "Box-Jenkins", "fit (%)", "fit val (%)", "fit cl (%)"]
    for width in (40, 60, 72):
        text = format_table(header, rows, width=width)
        words = {w for ln in text.splitlines() for w in ln.split()}
        assert {"ARMAX(3,3,1)", "BJ(3,2,2,3,1)", "closed-loop", "Box-Jenkins", "95.2000", "95.4800"} <= words, text
        # no narrower than the longest words allow, and no wider than that
        assert max(len(ln) for ln in text.splitlines()) == 72, text
    assert max(len(ln) for ln in format_table(header, rows, width=78).splitlines()) == 78
    assert format_table(header, rows, width=200).splitlines()[0].startswith("estimate         closed-loop OE")


def test_numeric_columns_right_aligned_and_floats_formatted():
    text = format_table(["c", "rmse"], [["DSMC", 0.22241], ["LQR", 10.5], ["PID", None]])
    lines = text.splitlines()
    assert lines[2].endswith("0.2224") and lines[3].endswith("10.5000") and lines[4].endswith("-")
    assert is_numeric("12.5 mm") and is_numeric("-1e-3") and not is_numeric("DSMC")


def test_markdown_escapes_pipes():
    assert markdown_table(["a|b"], [["x|y"]]).splitlines()[2] == "| x\\|y |"


def test_html_escapes_and_formats_inline():
    assert inline_html("<script>alert(1)</script> `x<y` **b**") == (
        "&lt;script&gt;alert(1)&lt;/script&gt; <code>x&lt;y</code> <strong>b</strong>"
    )


def test_html_report_is_self_contained(tmp_path):
    png = _png(tmp_path / "fig.png")
    rep = HtmlReport("Title <1>", "sub", footer="ehatrack test")
    for name in ("One", "Two", "Three"):
        rep.section(name)
    rep.section("One")  # same title twice: distinct ids
    rep.settings({"plant": "twin", "seed": 3, "dead band": 0.05})
    rep.table(["Controller", "RMSE (mm)"], [["DSMC", 0.2224], ["<b>", float("nan")]], caption="Table III", id="t3")
    rep.figure(png, "Fig. 4 - trajectory")
    rep.note("first")
    rep.note("second")
    rep.warning("the LQR run diverged")
    html_path, md_path = rep.write(tmp_path / "out")
    page = html_path.read_text()
    assert re.search(r'<img src="data:image/png;base64,[A-Za-z0-9+/=]+" alt="Fig. 4 - trajectory" width="\d+"', page)
    assert 'src="http' not in page and "<link" not in page and "<script" not in page
    assert page.count('id="one"') == 1 and 'id="one-2"' in page
    assert "<td>&lt;b&gt;</td>" in page and '<td class="num">-</td>' in page
    assert '<ul class="notes"><li>first</li><li>second</li></ul>' in page
    assert 'name="viewport"' in page and "@media print" in page
    md = md_path.read_text()
    assert "![Fig. 4 - trajectory](fig.png)" in md and "| DSMC | 0.2224 |" in md
    assert "- first\n- second\n\n" in md and md.rstrip().endswith("ehatrack test")


def _png(path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1])
    fig.savefig(path, dpi=50)
    plt.close(fig)
    return path
