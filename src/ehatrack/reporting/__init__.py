"""How results are shown: figures, progress, terminal tables, HTML reports.

Job: presentation helpers that know nothing of control --

- :mod:`.figures`: one colour per controller, the figure writer;
- :mod:`.progress`: :class:`~.progress.Progress`, a live bar on a terminal,
  periodic plain lines otherwise, silent with ``--quiet``;
- :mod:`.tables`: :func:`~.tables.format_table` (aligned console tables that
  wrap inside their columns) and :func:`~.tables.markdown_table`;
- :mod:`.html`: :class:`~.html.HtmlReport`, one self-contained ``.html`` file
  (embedded figures, tables, settings, notes; readable on a phone and in
  print) with the same content as ``.md`` beside it.

Inputs: figures, rows of cells, counts; outputs: files, terminal lines.
May import: :mod:`ehatrack.errors`, :mod:`ehatrack.jsonutil`, rich and matplotlib
(lazily: importing this package costs nothing).  Any stage that writes a
report may import it.
"""
