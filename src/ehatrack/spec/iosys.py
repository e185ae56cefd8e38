"""A ControllerSpec as python-control systems: the controller, its feedforward, its closed loop.

For python-control users (``control.input_output_response``, ``control.interconnect``,
``control.forced_response``, Bode plots); the run-time law itself is the C runtime's and this
module follows it step for step (``csrc/src/control``), as tests check against the C runner.

- :func:`controller_iosys`: the whole controller as a discrete ``nlsys`` with inputs ``y``
  (measured position, mm) and ``r_ahead`` (the reference ``r(k + preview)``, mm) and outputs
  ``u`` (V), ``v`` (the feedforward, V), ``s`` (the sliding variable) and ``r`` (``r(k)``): the
  observer, the feedforward filter with its preview, the switching law (sign, boundary layer,
  power rate) or the PID with its anti-windup, the safety block (saturation, rate limit,
  stroke guard).  :func:`initial_state` is the state the runtime's reset gives.
- :func:`feedforward_tf`: ``v = F r(k + preview)`` as a ``control.TransferFunction``.
- :func:`closed_loop_ss`: the loop on a plant model with the switching off and the limits not
  reached, ``r(k + preview) -> (y, u)``, as a ``control.StateSpace``; :func:`closed_loop_iosys`
  the full nonlinear loop as an interconnection of the controller and the plant.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import as_model
from ehatrack.spec.numbers import config_numbers

if TYPE_CHECKING:
    import control

    from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["controller_iosys", "initial_state", "feedforward_tf", "closed_loop_ss", "closed_loop_iosys"]

INPUTS = ["y", "r_ahead"]
OUTPUTS = ["u", "v", "s", "r"]


class _Layout:
    """Where each part of the controller's state sits in the nlsys state vector."""

    def __init__(self, cfg: dict):
        self.cfg = cfg
        nb, na, p = cfg["ff_nb"], cfg["ff_na"], cfg["ff_preview"]
        self.nr = max(nb, p + 1) - 1  # past r(k + P - i), i = 1..
        self.nv = na - 1  # past v(k - j), j = 1..
        self.n = cfg["n"]
        at = self.nr + self.nv
        if cfg["kind"] == 0:  # state feedback: x_hat, u(k-1), x_d
            self.xhat = slice(at, at + self.n)
            self.u_prev = at + self.n
            self.xd = slice(at + self.n + 1, at + 2 * self.n + 1)
            at += 2 * self.n + 1
        else:  # PID: integral, e(k-1), filtered difference, u(k-1)
            self.integ, self.e_prev, self.d, self.u_prev = at, at + 1, at + 2, at + 3
            at += 4
        self.fault = at
        self.size = at + 1
        # the numbers as Python floats and rows, for the step's float arithmetic
        n = self.n
        self.c = {
            "b": cfg["ff_b"].tolist(),
            "a": cfg["ff_a"].tolist(),
            "inv_a0": 1.0 / float(cfg["ff_a"][0]),
        }
        if cfg["kind"] == 0:
            self.c.update(
                phi=cfg["phi"].reshape(n, n).tolist(),
                phi_cl=cfg["phi_cl"].reshape(n, n).tolist(),
                gamma=cfg["gamma"].tolist(),
                psi=cfg["psi"].tolist(),
                m=cfg["obs_gain"].tolist(),
                c=cfg["c"].tolist(),
                k=cfg["k"].tolist(),
                k_sw=cfg["k_sw"] if cfg["switch_mode"] else 0.0,
            )


def _dot(a, b) -> float:
    """``sum a[i] b[i]`` in the runtime's order (eha_dot): the same rounding, so the same switching."""
    acc = 0.0
    for ai, bi in zip(a, b, strict=False):  # b may be longer (the reference history)
        acc += ai * bi
    return acc


def _matvec(m, x) -> list[float]:
    return [_dot(row, x) for row in m]


def _clamp(u: float, lo: float, hi: float) -> float:
    a = u if u < hi else hi  # eha_clamp
    return a if a > lo else lo


def _law(lay: _Layout, x: np.ndarray, y: float, r_ahead: float):
    """One controller step from state x: (the next state, u, v, s, r(k)), as the runtime computes it.

    Plain float arithmetic in the C code's order of operations (csrc/src/control/kernels.h):
    the sliding variable starts at round-off level on the nominal plant, and its sign decides
    the switching, so a different summation order would switch differently.
    """
    cfg, c = lay.cfg, lay.c
    xl = x.tolist()
    xn = list(xl)
    rh = [r_ahead, *xl[: lay.nr]]  # rh[i] = r(k + P - i)
    vh = xl[lay.nr : lay.nr + lay.nv]  # vh[j] = v(k - 1 - j)
    acc = _dot(c["b"], rh)
    for aj, vj in zip(c["a"][1:], vh, strict=True):
        acc -= aj * vj
    v = acc * c["inv_a0"]
    r_now = rh[cfg["ff_preview"]]
    xn[: lay.nr] = rh[:-1]
    if lay.nv:
        xn[lay.nr : lay.nr + lay.nv] = [v, *vh[:-1]]
    u_prev = xl[lay.u_prev]
    if cfg["kind"] == 0:
        xhat_prev, xd = xl[lay.xhat], xl[lay.xd]
        xbar = [pi + gi * u_prev for pi, gi in zip(_matvec(c["phi"], xhat_prev), c["gamma"], strict=True)]
        innovation = y - _dot(c["psi"], xbar)
        xhat = [xb + mi * innovation for xb, mi in zip(xbar, c["m"], strict=True)]
        s = _dot(c["c"], [xh - xdi for xh, xdi in zip(xhat, xd, strict=True)])
        w = v - _dot(c["k"], xhat)
        k_sw, mode, bl = c["k_sw"], cfg["switch_mode"], cfg["phi_bl"]
        if mode == 1:  # sign
            u_raw = w - k_sw if s > 0.0 else (w + k_sw if s < 0.0 else w)
        elif mode == 2:  # boundary layer
            q = s / bl
            u_raw = w - k_sw * (1.0 if q > 1.0 else (-1.0 if q < -1.0 else q))
        elif mode == 3:  # power rate
            sg = float((s > 0.0) - (s < 0.0))
            u_raw = w - k_sw * (sg * abs(s) ** bl)
        else:
            u_raw = w
        xn[lay.xhat] = xhat
        xn[lay.xd] = [pc + gi * v for pc, gi in zip(_matvec(c["phi_cl"], xd), c["gamma"], strict=True)]
    else:
        s = 0.0
        e = r_now - y
        kp, ki, kd, alpha = cfg["kp"], cfg["ki"], cfg["kd"], cfg["alpha"]
        d = alpha * xl[lay.d] + (1.0 - alpha) * (e - xl[lay.e_prev])
        u_pd = kp * e + kd * d
        integ = xl[lay.integ] + e
        u_try = u_pd + ki * integ
        windup = (u_try > cfg["u_max"] and ki * e > 0.0) or (u_try < cfg["u_min"] and ki * e < 0.0)
        if not windup:
            xn[lay.integ] = integ
        u_raw = u_pd + ki * xn[lay.integ]
        xn[lay.e_prev], xn[lay.d] = e, d
    fault = bool(xl[lay.fault]) or not (cfg["y_min"] <= y <= cfg["y_max"]) or not np.isfinite(u_raw)
    u = cfg["u_fault"] if fault else u_raw
    if cfg["du_max"] > 0.0:
        u = _clamp(u, u_prev - cfg["du_max"], u_prev + cfg["du_max"])
    u = _clamp(u, cfg["u_min"], cfg["u_max"])
    xn[lay.u_prev] = u
    xn[lay.fault] = float(fault)
    return np.array(xn), u, v, s, r_now


def controller_iosys(spec: ControllerSpec, name: str | None = None) -> control.NonlinearIOSystem:
    """The controller as a discrete python-control ``nlsys`` (switching and limits kept).

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    name : str, optional
        The system's name (the spec's name by default).

    Returns
    -------
    control.NonlinearIOSystem
        ``dt = spec.ts``; inputs ``y`` (mm) and ``r_ahead`` (``r(k + spec.preview)``, mm),
        outputs ``u`` (V), ``v`` (feedforward, V), ``s`` (sliding variable), ``r``
        (``r(k)``, mm).  Start it from :func:`initial_state`.
    """
    import control

    lay = _Layout(config_numbers(spec))

    def update(t, x, inp, params):
        return _law(lay, np.asarray(x, dtype=float), float(inp[0]), float(inp[1]))[0]

    def output(t, x, inp, params):
        _, u, v, s, r = _law(lay, np.asarray(x, dtype=float), float(inp[0]), float(inp[1]))
        return np.array([u, v, s, r])

    return control.nlsys(
        update,
        output,
        states=lay.size,
        inputs=INPUTS,
        outputs=OUTPUTS,
        dt=spec.ts,
        name=name or _name(spec),
    )


def _name(spec: ControllerSpec) -> str:
    return "".join(c if c.isalnum() else "_" for c in spec.name) or "controller"


def initial_state(spec: ControllerSpec, y0: float, r0: float) -> np.ndarray:
    """The controller's state after the runtime's reset: at rest at ``y0`` with reference ``r0``.

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    y0, r0 : float
        Position and reference at the start, mm.

    Returns
    -------
    ndarray
        The state vector of :func:`controller_iosys`.
    """
    cfg = config_numbers(spec)
    lay = _Layout(cfg)
    x = np.zeros(lay.size)
    dc = cfg["ff_b"].sum() / cfg["ff_a"].sum()
    x[: lay.nr] = r0
    x[lay.nr : lay.nr + lay.nv] = dc * r0
    u0 = cfg["u_eq"] * y0
    x[lay.u_prev] = u0
    if cfg["kind"] == 0:
        x[lay.xhat] = cfg["x_eq"] * y0
        x[lay.xd] = cfg["x_eq"] * r0
    else:
        x[lay.integ] = u0 / cfg["ki"] if cfg["ki"] != 0.0 else 0.0
        x[lay.e_prev] = r0 - y0
    return x


def feedforward_tf(spec: ControllerSpec) -> control.TransferFunction:
    """The feedforward ``v(k) = B(q^-1)/A(q^-1) r(k + preview)`` as a ``control.TransferFunction``.

    Parameters
    ----------
    spec : ControllerSpec
        The controller.

    Returns
    -------
    control.TransferFunction
        From ``r(k + preview)`` to ``v`` (V per mm), ``dt = spec.ts``; the coefficients in powers
        of ``z^-1`` written as a ratio of polynomials in ``z`` of one degree.  From ``r(k)`` it is
        this times ``z**spec.preview``.
    """
    import control

    n = max(spec.ff_b.size, spec.ff_a.size)
    num = np.concatenate([spec.ff_b, np.zeros(n - spec.ff_b.size)])
    den = np.concatenate([spec.ff_a, np.zeros(n - spec.ff_a.size)])
    return control.tf(num, den, spec.ts, inputs="r_ahead", outputs="v", name="feedforward")


def _plant(spec: ControllerSpec, plant) -> control.StateSpace:
    import control

    model = spec.model if plant is None else plant
    if model is None:
        raise EhatrackError(f"controller '{spec.name}' holds no model: give the plant")
    if isinstance(model, control.StateSpace):
        sys = model
    else:
        model = as_model(model)
        phi, gamma, psi = model.canonical()
        sys = control.ss(phi, gamma[:, None], psi[None, :], 0.0, model.ts)
    if sys.ninputs != 1 or sys.noutputs != 1 or np.any(np.asarray(sys.D) != 0.0):
        raise EhatrackError("the plant must be single-input, single-output and strictly proper")
    if not np.isclose(sys.dt, spec.ts):
        raise EhatrackError(f"the plant's sample time {sys.dt} s differs from the controller's {spec.ts} s")
    return control.ss(sys.A, sys.B, sys.C, sys.D, spec.ts, inputs="u", outputs="y", name="plant")


def closed_loop_ss(spec: ControllerSpec, plant=None) -> control.StateSpace:
    """The closed loop ``r(k + preview) -> (y, u)`` as a ``control.StateSpace``, switching off.

    Linear where the runtime's loop is linear: the switching term left out, the limits and the
    stroke guard not reached (within them it is exact).

    Parameters
    ----------
    spec : ControllerSpec
        The controller (state feedback or PID).
    plant : DiscreteModel, control.TransferFunction or control.StateSpace, optional
        The plant, V -> mm (the spec's design model by default).

    Returns
    -------
    control.StateSpace
        ``dt = spec.ts``, input ``r_ahead``, outputs ``y`` (mm) and ``u`` (V).  States: the
        plant's, then the controller's (observer ``x_hat(k-1)`` and ``u(k-1)``, or the PID's),
        then the feedforward filter's (for PID: the reference's preview delay).
    """
    import control

    g = _plant(spec, plant)
    ap, bp, cp = (np.asarray(m, dtype=float) for m in (g.A, g.B, g.C))
    npl = ap.shape[0]
    cfg = config_numbers(spec)
    if cfg["kind"] == 0:
        ff = control.ss(feedforward_tf(spec))
        af, bf, cf, df = (np.asarray(m, dtype=float) for m in (ff.A, ff.B, ff.C, ff.D))
        n = cfg["n"]
        phi, gamma, psi, m, k = cfg["phi"].reshape(n, n), cfg["gamma"], cfg["psi"], cfg["obs_gain"], cfg["k"]
        lm = np.eye(n) - np.outer(m, psi)  # x_hat = lm (phi x_hat(k-1) + gamma u(k-1)) + m y
        nf = af.shape[0]
        nx = npl + n + 1 + nf
        # u as a row over [x_plant, x_hat(k-1), u(k-1), x_ff] plus du * r_ahead; x_hat likewise
        xhat_rows = np.hstack([np.outer(m, cp[0]), lm @ phi, (lm @ gamma)[:, None], np.zeros((n, nf))])
        u_row = np.concatenate([np.zeros(npl + n + 1), cf[0]]) - k @ xhat_rows
        du = df[0, 0]
        a = np.zeros((nx, nx))
        b = np.zeros((nx, 1))
        a[:npl] = np.outer(bp[:, 0], u_row)
        a[:npl, :npl] += ap
        b[:npl, 0] = bp[:, 0] * du
        a[npl : npl + n] = xhat_rows
        a[npl + n] = u_row
        b[npl + n, 0] = du
        a[npl + n + 1 :, npl + n + 1 :] = af
        b[npl + n + 1 :, 0] = bf[:, 0]
        c = np.vstack([np.concatenate([cp[0], np.zeros(nx - npl)]), u_row])
        d = np.array([[0.0], [du]])
        return control.ss(a, b, c, d, spec.ts, inputs="r_ahead", outputs=["y", "u"], name=f"{_name(spec)}_loop")
    # PID on e = r(k) - y, r(k) = z^-P r(k + P); its states: the integral, e(k-1) and the filtered
    # difference of the previous sample (the runtime's positional form, anti-windup not reached)
    ts, p = spec.ts, int(spec.preview)
    kp, ki, kd, al = spec.kp, spec.ki, spec.kd, spec.alpha
    pid = control.ss(
        [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -(1.0 - al), al]],
        [[1.0], [1.0], [1.0 - al]],
        [[ki, -kd * (1.0 - al), kd * al]],
        [[kp + kd * (1.0 - al) + ki]],
        ts,
        inputs="e",
        outputs="u",
        name="pid",
    )
    delay = control.ss(control.tf([1.0], [1.0] + [0.0] * p, ts), inputs="r_ahead", outputs="r", name="preview")
    error = control.summing_junction(inputs=["r", "-y"], output="e", dt=ts)
    loop = control.interconnect([g, delay, error, pid], inplist=["r_ahead"], outlist=["y", "u"], dt=ts)
    return control.ss(
        loop.A, loop.B, loop.C, loop.D, ts, inputs="r_ahead", outputs=["y", "u"], name=f"{_name(spec)}_loop"
    )


def closed_loop_iosys(spec: ControllerSpec, plant=None) -> control.InterconnectedSystem:
    """The full loop (switching, limits and safety kept): the controller on a linear plant.

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    plant : DiscreteModel, control.TransferFunction or control.StateSpace, optional
        The plant, V -> mm (the spec's design model by default).

    Returns
    -------
    control.InterconnectedSystem
        Input ``r_ahead`` (``r(k + preview)``, mm), outputs ``y`` (mm), ``u`` (V), ``v`` and
        ``s``, ``r``; its state is the plant's, then the controller's (:func:`initial_state`).
    """
    import control

    ctrl = controller_iosys(spec, name="controller")
    g = _plant(spec, plant)
    return control.interconnect(
        [g, ctrl],
        inplist=["controller.r_ahead"],
        outlist=["plant.y", "controller.u", "controller.v", "controller.s", "controller.r"],
        connections=[["controller.y", "plant.y"], ["plant.u", "controller.u"]],
        inputs=["r_ahead"],
        outputs=["y", "u", "v", "s", "r"],
        dt=spec.ts,
        name=f"{_name(spec)}_loop",
    )
