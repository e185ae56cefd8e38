"""Reports as one self-contained HTML file (and the same content as markdown).

A :class:`HtmlReport` is a list of blocks -- sections, paragraphs, settings,
tables, figures, notes, warnings -- written by :meth:`HtmlReport.write` as
``<stem>.html`` (figures embedded as PNG data, CSS inline, no script, nothing
fetched: it opens from a mail attachment or a USB stick) and ``<stem>.md``
beside it (figures referenced by file name).  The page reads on a phone (tables
scroll sideways inside their box, figures shrink to the screen) and in print
(no navigation, no split tables or figures, black on white).

Inline text may use ``code`` in backticks and **bold** in double asterisks;
everything else is escaped.

Example
-------
>>> import tempfile, pathlib
>>> from ehatrack.reporting.html import HtmlReport
>>> rep = HtmlReport("Robustness of DSMC-2DOF", "supply pressure 50-100 bar on the twin")
>>> rep.settings({"plant": "twin", "controllers": "DSMC, LQR, PID", "seed": 1})
>>> rep.section("Results")
>>> rep.table(["Controller", "RMSE (mm)"], [["DSMC", 0.2224], ["LQR", 0.4495]], caption="RMSE", id="rmse")
>>> rep.note("the paper's numbers come from its bench; ours from the twin")
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> html_path, md_path = rep.write(folder, "robustness")
>>> (html_path.name, md_path.name)
('robustness.html', 'robustness.md')
>>> '<table id="rmse"' in html_path.read_text()
True

A figure is added from a PNG file (``rep.figure(path, "Fig. 4 - ...")``) and
embedded when the report is written.
"""

from __future__ import annotations

import base64
import html
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ehatrack.reporting.tables import cell_text, column_alignments, markdown_table

__all__ = ["HtmlReport", "inline_html", "CSS"]

#: The report's style sheet: system fonts, a readable measure, tables that scroll
#: on narrow screens, a dark variant, and print rules.
CSS = """
:root { color-scheme: light dark; --fg: #1f2328; --muted: #59636e; --bg: #ffffff; --line: #d1d9e0;
  --head: #f6f8fa; --accent: #0969da; --warn: #fff8c5; --warn-line: #d4a72c; --code: #eff1f3; }
@media (prefers-color-scheme: dark) {
  :root { --fg: #e6edf3; --muted: #9198a1; --bg: #0d1117; --line: #3d444d; --head: #151b23;
    --accent: #4493f8; --warn: #2e2a1a; --warn-line: #9e6a03; --code: #262c36; }
  figure img { background: #fff; }
}
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; }
body { margin: 0 auto; padding: 1rem 1rem 3rem; max-width: 64rem; color: var(--fg); background: var(--bg);
  font: 16px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
h1 { font-size: 1.6rem; line-height: 1.25; margin: .5rem 0 .25rem; }
h2 { font-size: 1.3rem; margin: 2rem 0 .5rem; padding-bottom: .2rem; border-bottom: 1px solid var(--line); }
h3 { font-size: 1.05rem; margin: 1.25rem 0 .4rem; }
p, ul { margin: .5rem 0; }
.subtitle { color: var(--muted); margin: 0 0 1rem; }
code { font: .88em ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; background: var(--code);
  padding: .05em .3em; border-radius: 4px; overflow-wrap: anywhere; }
a { color: var(--accent); }
nav { font-size: .92rem; margin: 1rem 0; padding: .5rem .75rem; border: 1px solid var(--line); border-radius: 6px; }
nav ol { margin: .25rem 0; padding-left: 1.25rem; }
.scroll { overflow-x: auto; -webkit-overflow-scrolling: touch; margin: .5rem 0 1rem; max-width: 100%; }
table { border-collapse: collapse; font-size: .9rem; }
caption { text-align: left; font-weight: 600; padding: .25rem 0; caption-side: top; }
th, td { padding: .3rem .65rem; border-bottom: 1px solid var(--line); text-align: left; vertical-align: top; }
td:first-child, th:first-child { white-space: nowrap; }
thead th { background: var(--head); border-bottom: 2px solid var(--line); white-space: nowrap; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.settings th { font-weight: 600; white-space: nowrap; }
figure { margin: 1rem 0 1.5rem; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid var(--line); border-radius: 4px; }
figcaption { color: var(--muted); font-size: .92rem; margin-top: .35rem; }
.callout { border-left: 4px solid var(--warn-line); background: var(--warn); padding: .5rem .75rem;
  margin: .75rem 0; border-radius: 0 6px 6px 0; }
.notes li { margin: .25rem 0; }
footer { color: var(--muted); font-size: .85rem; margin-top: 2rem; border-top: 1px solid var(--line);
  padding-top: .5rem; }
@media (max-width: 40rem) {
  body { padding: .6rem .6rem 2rem; font-size: 15px; } h1 { font-size: 1.35rem; }
  table { font-size: .8rem; } th, td { padding: .25rem .45rem; }
}
@media print {
  :root { --fg: #000; --muted: #333; --bg: #fff; --line: #999; --head: #eee; --warn: #fff; --code: #f3f3f3; }
  body { max-width: none; padding: 0; font-size: 10pt; }
  nav { display: none; }
  .scroll { overflow: visible; }
  table { font-size: 8.5pt; }
  figure, table, .callout { break-inside: avoid; }
  h2, h3 { break-after: avoid; }
  a { color: inherit; text-decoration: none; }
}
"""


def inline_html(text: str) -> str:
    """Escape ``text`` for HTML, then turn ```code``` and ``**bold**`` into tags."""
    out = html.escape(str(text), quote=True)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", out)


def _slug(text: str) -> str:
    s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")
    return s or "section"


def _png_size(data: bytes) -> tuple[int, int] | None:
    """Width and height of PNG bytes (from the IHDR chunk), or None if not a PNG."""
    if len(data) >= 24 and data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
        w, h = struct.unpack(">II", data[16:24])
        return int(w), int(h)
    return None


@dataclass
class _Block:
    kind: str
    text: str = ""
    level: int = 2
    id: str = ""
    items: list = field(default_factory=list)
    header: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    align: list = field(default_factory=list)
    path: Path | None = None


class HtmlReport:
    """A report built block by block, written as self-contained HTML and as markdown.

    Parameters
    ----------
    title : str
        The page title (``<h1>``).
    subtitle : str, optional
        One line under the title (what was run, on what).
    footer : str, optional
        Small print at the end (e.g. the ehatrack version).
    """

    def __init__(self, title: str, subtitle: str | None = None, footer: str | None = None):
        self.title, self.subtitle, self.footer = title, subtitle, footer
        self.blocks: list[_Block] = []
        self._ids: set[str] = set()

    def _unique(self, base: str) -> str:
        ident, i = base, 2
        while ident in self._ids:
            ident, i = f"{base}-{i}", i + 1
        self._ids.add(ident)
        return ident

    # -- building ------------------------------------------------------------------------------------------------

    def section(self, title: str, id: str | None = None, level: int = 2) -> None:
        """Start a section (``level`` 2) or a subsection (``level`` 3); level-2 ones are listed in the contents."""
        self.blocks.append(_Block("heading", title, level=level, id=self._unique(id or _slug(title))))

    def text(self, text: str) -> None:
        """A paragraph."""
        self.blocks.append(_Block("text", text))

    def bullets(self, items: Sequence[str]) -> None:
        """A bulleted list."""
        self.blocks.append(_Block("bullets", items=[str(i) for i in items]))

    def note(self, text: str) -> None:
        """A note; consecutive notes form one list."""
        self.blocks.append(_Block("note", text))

    def warning(self, text: str) -> None:
        """A highlighted statement the reader must not miss (a diverging run, an option cut short)."""
        self.blocks.append(_Block("warning", text))

    def settings(self, values: Mapping[str, object], caption: str = "Settings of this run") -> None:
        """What the run used, as a two-column table (name, value)."""
        rows = [[str(k), f"{v:g}" if isinstance(v, float) else cell_text(v)] for k, v in values.items()]
        self.blocks.append(_Block("settings", caption, id=self._unique("settings"), rows=rows))

    def table(
        self,
        header: Sequence[str],
        rows: Sequence[Sequence],
        caption: str | None = None,
        id: str | None = None,
        digits: int = 4,
        align: Sequence[str] | None = None,
    ) -> None:
        """A data table.

        Parameters
        ----------
        header : sequence of str
            Column titles.
        rows : sequence of sequences
            Cells: strings or numbers (floats get ``digits`` decimals).
        caption : str, optional
            Shown above the table.
        id : str, optional
            HTML id (for links and tests); derived from the caption otherwise.
        digits : int
            Decimals of float cells.
        align : sequence of {"left", "right", "center"}, optional
            Per column; numeric columns are right-aligned by default.
        """
        text_rows = [[cell_text(c, digits) for c in row] for row in rows]
        header = [str(h) for h in header]
        self.blocks.append(
            _Block(
                "table",
                caption or "",
                id=self._unique(id or _slug(caption or "table")),
                header=header,
                rows=text_rows,
                align=column_alignments(header, text_rows, align),
            )
        )

    def figure(self, path, caption: str, alt: str | None = None) -> None:
        """A PNG figure (read and embedded when the report is written)."""
        self.blocks.append(_Block("figure", caption, path=Path(path), items=[alt or caption]))

    # -- writing -------------------------------------------------------------------------------------------------

    def to_html(self) -> str:
        """The whole page as one string."""
        body = []
        contents = [b for b in self.blocks if b.kind == "heading" and b.level == 2]
        i = 0
        while i < len(self.blocks):
            b = self.blocks[i]
            if b.kind == "note":
                notes = []
                while i < len(self.blocks) and self.blocks[i].kind == "note":
                    notes.append(f"<li>{inline_html(self.blocks[i].text)}</li>")
                    i += 1
                body.append('<ul class="notes">' + "".join(notes) + "</ul>")
                continue
            body.append(self._block_html(b))
            i += 1
        head = f"<h1>{inline_html(self.title)}</h1>"
        if self.subtitle:
            head += f'\n<p class="subtitle">{inline_html(self.subtitle)}</p>'
        nav = ""
        if len(contents) > 2:
            links = "".join(f'<li><a href="#{b.id}">{inline_html(b.text)}</a></li>' for b in contents)
            nav = f'<nav aria-label="Contents"><strong>Contents</strong><ol>{links}</ol></nav>'
        foot = f"<footer>{inline_html(self.footer)}</footer>" if self.footer else ""
        return (
            "<!DOCTYPE html>\n"
            '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{html.escape(self.title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<header>{head}</header>\n"
            f"{nav}\n<main>\n" + "\n".join(body) + f"\n</main>\n{foot}\n</body>\n</html>\n"
        )

    def _block_html(self, b: _Block) -> str:
        if b.kind == "heading":
            return f'<h{b.level} id="{b.id}">{inline_html(b.text)}</h{b.level}>'
        if b.kind == "text":
            return f"<p>{inline_html(b.text)}</p>"
        if b.kind == "bullets":
            return "<ul>" + "".join(f"<li>{inline_html(t)}</li>" for t in b.items) + "</ul>"
        if b.kind == "warning":
            return f'<p class="callout" role="note"><strong>Note:</strong> {inline_html(b.text)}</p>'
        if b.kind == "settings":
            rows = "".join(
                f'<tr><th scope="row">{inline_html(k)}</th><td>{inline_html(v)}</td></tr>' for k, v in b.rows
            )
            return (
                f'<div class="scroll"><table class="settings" id="{b.id}">'
                f"<caption>{inline_html(b.text)}</caption><tbody>{rows}</tbody></table></div>"
            )
        if b.kind == "table":
            cls = [' class="num"' if a == "right" else "" for a in b.align]
            head = "".join(f'<th scope="col"{c}>{inline_html(h)}</th>' for h, c in zip(b.header, cls, strict=True))
            rows = "".join(
                "<tr>" + "".join(f"<td{c}>{inline_html(v)}</td>" for v, c in zip(r, cls, strict=True)) + "</tr>"
                for r in b.rows
            )
            cap = f"<caption>{inline_html(b.text)}</caption>" if b.text else ""
            return (
                f'<div class="scroll"><table id="{b.id}">{cap}<thead><tr>{head}</tr></thead>'
                f"<tbody>{rows}</tbody></table></div>"
            )
        if b.kind == "figure":
            assert b.path is not None
            data = b.path.read_bytes()
            size = _png_size(data)
            dims = f' width="{size[0]}" height="{size[1]}"' if size else ""
            src = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
            return (
                f'<figure id="{_slug(b.path.stem)}"><img src="{src}" alt="{html.escape(b.items[0])}"{dims}>'
                f"<figcaption>{inline_html(b.text)}</figcaption></figure>"
            )
        raise ValueError(f"unknown block {b.kind!r}")  # pragma: no cover

    def to_markdown(self) -> str:
        """The same report as markdown; figures are linked by file name."""
        lines = [f"# {self.title}", ""]
        if self.subtitle:
            lines += [self.subtitle, ""]
        for i, b in enumerate(self.blocks):
            if b.kind == "heading":
                lines += ["#" * b.level + " " + b.text, ""]
            elif b.kind == "text":
                lines += [b.text, ""]
            elif b.kind == "bullets":
                lines += [f"- {t}" for t in b.items] + [""]
            elif b.kind == "note":
                lines.append(f"- {b.text}")
                if i + 1 == len(self.blocks) or self.blocks[i + 1].kind != "note":
                    lines.append("")
            elif b.kind == "warning":
                lines += [f"> **Note:** {b.text}", ""]
            elif b.kind == "settings":
                lines += [f"**{b.text}**", "", markdown_table(["Setting", "Value"], b.rows), ""]
            elif b.kind == "table":
                lines += ([f"**{b.text}**", ""] if b.text else []) + [markdown_table(b.header, b.rows), ""]
            elif b.kind == "figure":
                assert b.path is not None
                lines += [f"![{b.items[0]}]({b.path.name})", "", f"*{b.text}*", ""]
        if self.footer:
            lines += ["---", "", self.footer, ""]
        return "\n".join(lines)

    def write(self, folder, stem: str = "report") -> tuple[Path, Path]:
        """Write ``<stem>.html`` and ``<stem>.md`` into ``folder`` (created if needed); return both paths."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        html_path, md_path = folder / f"{stem}.html", folder / f"{stem}.md"
        html_path.write_text(self.to_html(), encoding="utf-8")
        md_path.write_text(self.to_markdown(), encoding="utf-8")
        return html_path, md_path
