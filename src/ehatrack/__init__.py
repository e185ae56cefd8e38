"""ehatrack: 2-DOF robust position control of non-minimum-phase electro-hydraulic actuators."""
from .errors import EhatrackError
from .model import DiscreteModel, as_model, paper_model

__version__ = "0.1.0"

__all__ = ["EhatrackError", "DiscreteModel", "as_model", "paper_model", "__version__"]
