"""One name per controller: the names ``reproduce`` gives and the structure each one means.

``DSMC``, ``LQR`` and ``PID`` are the paper's three designs; ``DSMC+DOB`` and
``LQR+DOB`` are the same DSMC and LQR with a disturbance-estimating observer
(``ehatrack reproduce``'s extensions).  A campaign or a tuning run that calls a
controller by one of these names must mean that structure, so that a table of
``DSMC+DOB`` results always describes the same kind of controller: the design,
the switching law (DSMC: the paper's sign switching) and whether the observer
estimates a disturbance.  Parameter values (rho, R, noise levels) may differ;
the structure may not.
"""

from __future__ import annotations

__all__ = ["STANDARD_NAMES", "standard_name", "name_conflict"]

#: name -> (design kind, switching law or None for any, disturbance observer)
STANDARD_NAMES = {
    "DSMC": ("dsmc", "sign", False),
    "LQR": ("lqr", None, False),
    "PID": ("pid", None, False),
    "DSMC+DOB": ("dsmc", "sign", True),
    "LQR+DOB": ("lqr", None, True),
}


def _structure(kind: str, params) -> tuple[str, str | None, bool]:
    dob = kind != "pid" and float(getattr(params, "disturbance_noise", 0.0) or 0.0) > 0.0
    switching = getattr(params, "switching", "sign") if kind == "dsmc" else None
    return kind, switching, dob


def standard_name(kind: str, params) -> str | None:
    """The standard name of a design of ``kind`` with ``params`` (a DesignParams), or None.

    A DSMC with sign switching and no disturbance estimate is ``"DSMC"``, with
    one ``"DSMC+DOB"``; a DSMC with a boundary layer has no standard name.
    """
    k, sw, dob = _structure(kind, params)
    for name, (nk, nsw, ndob) in STANDARD_NAMES.items():
        if nk == k and (nsw is None or nsw == sw) and ndob == dob:
            return name
    return None


def name_conflict(name: str, kind: str, params) -> str | None:
    """Why ``name`` does not fit a design of ``kind`` with ``params`` (None when it fits or is not standard).

    Parameters
    ----------
    name : str
        The controller's name.
    kind : str
        ``"dsmc"``, ``"lqr"`` or ``"pid"``.
    params : DesignParams
        Its design parameters.
    """
    if name not in STANDARD_NAMES:
        return None
    want = STANDARD_NAMES[name]
    k, sw, dob = _structure(kind, params)
    if (k, dob) == (want[0], want[2]) and (want[1] is None or want[1] == sw):
        return None
    what = f'design = "{want[0]}"' + (f', switching = "{want[1]}"' if want[1] else "")
    what += ", with a disturbance estimate (disturbance_noise > 0)" if want[2] else ", no disturbance estimate"
    has = f'design = "{k}"' + (f', switching = "{sw}"' if sw else "")
    has += f", disturbance_noise = {getattr(params, 'disturbance_noise', 0.0):g}" if k != "pid" else ""
    fits = standard_name(kind, params)
    hint = f'call it "{fits}"' if fits else f'give it a name of its own (e.g. "{name}-{sw or k}")'
    return f"{name} is ehatrack's name for {what}; this one has {has}: {hint}"
