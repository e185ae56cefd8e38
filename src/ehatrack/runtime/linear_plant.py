"""The discrete linear plant of the C runtime (``plant/linear.h``).

Eq. (10) (or any :class:`~ehatrack.model.discrete.DiscreteModel`) with the
non-idealities the paper names: command saturation, valve dead band and a
noisy, quantised position sensor.  The nonlinear bench model lives in
:mod:`ehatrack.twin`.
"""

from __future__ import annotations

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, as_model
from ehatrack.runtime import binding

__all__ = ["LinearPlant"]


class LinearPlant(binding.Plant):
    """Linear plant ``x+ = Phi x + Gamma deadzone(sat(u))``, ``y = Psi x + noise``.

    Parameters
    ----------
    model : DiscreteModel or control.TransferFunction
        Plant model, V -> mm.
    deadband : float
        Dead band half-width of the valve, V.
    noise_std : float
        Sensor noise standard deviation, mm.
    quant : float
        Sensor quantisation step, mm (0: none).
    seed : int
        Noise seed; identical seeds give identical runs.
    u_limits : tuple of float
        Command saturation, V.
    """

    kind = "linear"

    def __init__(
        self,
        model,
        deadband: float = 0.0,
        noise_std: float = 0.0,
        quant: float = 0.0,
        seed: int = 0,
        u_limits: tuple[float, float] = (-10.0, 10.0),
    ):
        self.model: DiscreteModel = as_model(model)
        if self.model.order > binding.MAX_ORDER:
            raise EhatrackError(f"plant order {self.model.order} exceeds the runtime's limit {binding.MAX_ORDER}")
        for name, val in (("deadband", deadband), ("noise_std", noise_std), ("quant", quant)):
            if not (np.isfinite(val) and val >= 0):
                raise EhatrackError(f"plant {name} must be a non-negative number, got {val!r}")
        if int(seed) != seed or seed < 0:
            raise EhatrackError(f"the noise seed must be a non-negative integer, got {seed!r}")
        self.deadband, self.noise_std, self.quant, self.seed = (
            float(deadband),
            float(noise_std),
            float(quant),
            int(seed),
        )
        self.u_limits = (float(u_limits[0]), float(u_limits[1]))
        so = binding.lib()
        self._buf = binding.instance_buffer(so.eha_sizeof_plant_linear())
        phi, gamma, psi = self.model.canonical()
        self._x_eq, _ = self.model.equilibrium()
        code = so.eha_plant_linear_init(
            self._buf,
            self.model.order,
            binding.as_c_array(phi),
            binding.as_c_array(gamma),
            binding.as_c_array(psi),
            self.u_limits[0],
            self.u_limits[1],
            self.deadband,
            self.noise_std,
            self.quant,
            self.seed,
        )
        binding.check_status(code, "linear plant")
        self.reset(0.0)

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return self.model.ts

    def reset(self, y0: float) -> None:
        """At rest at position ``y0`` (mm); reseeds the noise."""
        x0 = binding.as_c_array(self._x_eq * float(y0))
        binding.lib().eha_plant_linear_reset(self._buf, x0)

    def c_runner(self):
        """The C runner of this plant kind and the instance it steps (``binding.run_loop``)."""
        return binding.lib().eha_run_linear, self._buf

    def interface(self) -> binding.CPlantInterface:
        return binding.lib().eha_plant_linear_interface(self._buf)

    def describe(self) -> dict:
        """Plain description for reports."""
        return {
            "kind": self.kind,
            "model": {"num": self.model.num.tolist(), "den": self.model.den.tolist(), "ts": self.model.ts},
            "deadband": self.deadband,
            "noise_std": self.noise_std,
            "quant": self.quant,
            "seed": self.seed,
            "u_limits": list(self.u_limits),
        }
