"""A spec as the plain numbers of the C ``eha_controller_config_t``.

The runtime binding copies them into the C struct; the C header export
prints them.  The derived matrices (the canonical state space of the design
model, ``Phi_cl``, the rest state) are computed here, never stored in a spec.
"""

from __future__ import annotations

import math

import numpy as np

from ehatrack.model.disturbance import augment_disturbance
from ehatrack.spec.vocabulary import CONTROLLER_KINDS, SWITCHING_MODES

__all__ = ["config_numbers", "CONFIG_FIELDS"]

#: Fields of ``eha_controller_config_t`` in declaration order.
CONFIG_FIELDS = (
    "kind",
    "n",
    "phi",
    "gamma",
    "psi",
    "obs_gain",
    "x_eq",
    "u_eq",
    "k",
    "c",
    "phi_cl",
    "k_sw",
    "switch_mode",
    "phi_bl",
    "ff_nb",
    "ff_na",
    "ff_preview",
    "ff_b",
    "ff_a",
    "obs_dist",
    "comp_db",
    "comp_db_width",
    "comp_fc",
    "comp_v_width",
    "ilc_gain",
    "ilc_q",
    "kp",
    "ki",
    "kd",
    "alpha",
    "u_min",
    "u_max",
    "du_max",
    "y_min",
    "y_max",
    "u_fault",
    "sched_on",
    "k_hold",
    "m_hold",
    "sched_settle",
    "sched_ramp",
    "sched_eps",
    "valve_on",
    "valve_edge",
    "valve_edge_max",
    "valve_ramp",
    "valve_tail",
    "valve_rate_edge",
    "valve_rate_gain",
    "valve_margin",
)


def _extended(spec) -> dict:
    """The scheduled chain's fields: the hold design (its disturbance entry 1, as the law's) and the valve."""
    d: dict = dict(sched_on=0, sched_settle=0, sched_ramp=1, sched_eps=1e-9, valve_on=0, valve_edge=0.0)
    d.update(valve_edge_max=0.0, valve_ramp=1, valve_tail=1, valve_rate_edge=0.0, valve_rate_gain=0.0)
    d.update(valve_margin=0.0)
    if spec.kind != "state":
        return d
    sch, valve = spec.schedule, spec.valve
    lead = valve.ramp if valve.active else 0
    if sch.active:
        k_hold = np.asarray(sch.hold_k, dtype=float)
        if spec.disturbance:
            k_hold = np.append(k_hold, 1.0)
        settle, ramp = sch.samples(spec.ts, lead)
        d.update(
            sched_on=1,
            k_hold=k_hold,
            m_hold=np.asarray(sch.hold_gain, dtype=float),
            sched_settle=settle,
            sched_ramp=ramp,
            sched_eps=sch.threshold,
        )
    if valve.active:
        d.update(
            valve_on=1,
            valve_edge=valve.edge,
            valve_edge_max=valve.edge_max,
            valve_ramp=valve.ramp,
            valve_tail=valve.tail,
            valve_rate_edge=valve.rate_edge,
            valve_rate_gain=valve.rate_gain,
            valve_margin=valve.margin,
        )
        if sch.active:
            d["sched_eps"] = sch.threshold
    return d


def config_numbers(spec) -> dict:
    """Field name -> value (scalars, or 1-D arrays of the used length).

    Parameters
    ----------
    spec : ControllerSpec
        The controller.

    Returns
    -------
    dict
        Keys are the fields of ``eha_controller_config_t``; arrays hold only
        the used entries (``n``, ``n*n`` row-major, ``ff_nb``, ``ff_na``).
    """
    d: dict = {"kind": CONTROLLER_KINDS[spec.kind], "n": 0, "u_eq": 0.0}
    if spec.model is not None:
        x_eq, u_eq = spec.model.equilibrium()
        d["u_eq"] = u_eq
    if spec.kind == "state":
        phi, gamma, psi = spec.model.canonical()
        phi_cl = phi - np.outer(gamma, spec.k)
        k, c = spec.k, spec.c
        if spec.disturbance:
            # The runtime sees an (n+1)-state model whose last state is the input
            # disturbance d: the law subtracts it (gain 1), the surface ignores it.
            phi, gamma, psi = augment_disturbance(phi, gamma, psi)
            phi_cl = np.pad(phi_cl, ((0, 1), (0, 1)))
            k, c, x_eq = np.append(k, 1.0), np.append(c, 0.0), np.append(x_eq, 0.0)
        d.update(
            n=phi.shape[0],
            phi=phi.ravel(),
            gamma=gamma,
            psi=psi,
            obs_gain=spec.observer_gain,
            x_eq=x_eq,
            k=k,
            c=c,
            phi_cl=phi_cl.ravel(),
            k_sw=spec.k_sw,
            switch_mode=SWITCHING_MODES[spec.switching],
            phi_bl=spec.boundary,
        )
    d.update(
        ff_nb=spec.ff_b.size,
        ff_na=spec.ff_a.size,
        ff_preview=int(spec.preview),
        ff_b=spec.ff_b,
        ff_a=spec.ff_a,
        kp=spec.kp,
        ki=spec.ki,
        kd=spec.kd,
        alpha=spec.alpha,
    )
    lim = spec.limits
    d.update(
        u_min=lim.u_min,
        u_max=lim.u_max,
        du_max=lim.du_max,
        u_fault=lim.u_fault,
        y_min=-math.inf if lim.y_min is None else lim.y_min,
        y_max=math.inf if lim.y_max is None else lim.y_max,
    )
    d.update(obs_dist=0, comp_db=0.0, comp_db_width=0.0, comp_fc=0.0, comp_v_width=0.0, ilc_gain=0.0, ilc_q=0.0)
    if spec.kind == "state":
        d["obs_dist"] = int(spec.disturbance)
        comp = spec.compensation
        if comp.active:
            d.update(
                comp_db=comp.deadband,
                comp_db_width=comp.deadband_width,
                comp_fc=comp.friction,
                comp_v_width=comp.speed_width * spec.ts,
            )
        if spec.ilc.gain > 0:
            d.update(ilc_gain=spec.ilc.gain, ilc_q=spec.ilc.pole(spec.ts))
    d.update(_extended(spec))
    ints = {
        "kind",
        "n",
        "switch_mode",
        "ff_nb",
        "ff_na",
        "ff_preview",
        "obs_dist",
        "sched_on",
        "sched_settle",
        "sched_ramp",
        "valve_on",
        "valve_ramp",
        "valve_tail",
    }
    return {
        key: (int(v) if key in ints else np.asarray(v, dtype=float).ravel() if isinstance(v, np.ndarray) else float(v))
        for key, v in d.items()
    }
