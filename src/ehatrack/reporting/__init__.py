"""How results are shown: figure style, progress on the terminal.

Job: presentation helpers that know nothing of control — one colour per
controller and the figure writer (:mod:`.figures`), progress of long jobs
(:mod:`.progress`).  Inputs: figures, counts; outputs: files, terminal lines.

May import: :mod:`ehatrack.errors` and plotting libraries (lazily).
Any stage that writes a report may import it.
"""
