"""Studies: many experiments and their reports.

Job: the paper's study recomputed (:mod:`.reproduce`, its tables, figures
and report in :mod:`.report`), the robustness study (:mod:`.robustness`),
the DSMC variants (:mod:`.variants`) and the identification experiment on
a plant (:mod:`.ident_experiment`).  Inputs: design parameters, plant
settings, trajectories; outputs: results with ``to_json()`` and report files.

May import: everything below it (:mod:`ehatrack.experiment` and down).
Only :mod:`ehatrack.cli` imports it.
"""
