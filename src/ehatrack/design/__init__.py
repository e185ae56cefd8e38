"""Controller design: from a model and design parameters to a ControllerSpec.

Job: the paper's laws and what a user adds to them — discrete sliding mode
control and LQR (:mod:`.statefeedback`), PID and Ziegler-Nichols
(:mod:`.pid`), ZPETC and the other feedforwards (:mod:`.feedforward`),
observers of the unmeasured state (:mod:`.observer`) — and the one entry
point that every path calls (:mod:`.api`: :class:`DesignParams`,
:func:`design`, :func:`design_all`).  Every design rule and check lives behind it.  Inputs: a
:class:`~ehatrack.model.DiscreteModel` (or python-control LTI) and
parameters; outputs: :class:`~ehatrack.spec.ControllerSpec`.

May import: :mod:`ehatrack.model`, :mod:`ehatrack.spec`, :mod:`ehatrack.errors`.
"""

from ehatrack.design.api import (
    DesignParams,
    design,
    design_all,
    design_observer,
    paper_designs,
    pid_spec,
    state_feedback_spec,
)

__all__ = [
    "design",
    "DesignParams",
    "design_all",
    "paper_designs",
    "design_observer",
    "state_feedback_spec",
    "pid_spec",
]
