"""The C runtime from Python: one controller step, one plant sample, a whole closed loop.

Job: run specs in the C runtime (``csrc/``) and nothing else — every
run-time step is C.  :mod:`.binding` loads the library and mirrors its
structs, :mod:`.controller` is one ``eha_controller_t`` built from a spec,
:mod:`.linear_plant` the discrete linear plant, :mod:`.simulate` the batch
closed-loop runner.  Inputs: :class:`~ehatrack.spec.ControllerSpec`, a plant,
reference samples; outputs: per-sample logs (:class:`SimulationResult`).

May import: :mod:`ehatrack.spec`, :mod:`ehatrack.model`, :mod:`ehatrack.errors`.
Never the design code.
"""

from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import SimulationResult, simulate

__all__ = ["Controller", "LinearPlant", "SimulationResult", "simulate"]
