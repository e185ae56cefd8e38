"""Models of the actuator: the discrete model designs work on, the physical model, the paper's numbers.

Job: describe the plant.  :class:`DiscreteModel` is the strictly proper SISO
transfer function of eq. (7)-(10) with its canonical state space (MATLAB
``tf2ss`` form, newest state first); :mod:`.physical` is the linearised
valve-cylinder model of eq. (1)-(6) and its discretisation; :mod:`.paper`
holds the paper's published constants (eq. 10, Table I-III).  Inputs: numbers
or python-control ``TransferFunction``/``StateSpace``; outputs: models.

May import: :mod:`ehatrack.errors`, :mod:`ehatrack.jsonutil`.  Imported by
every later stage.
"""

from ehatrack.model.discrete import PAPER_TS, DiscreteModel, as_model, paper_model

__all__ = ["DiscreteModel", "as_model", "paper_model", "PAPER_TS"]
