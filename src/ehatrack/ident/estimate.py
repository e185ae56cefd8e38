"""One entry point for every estimator: :func:`identify`."""

from __future__ import annotations

from ehatrack.ident.arx import arx
from ehatrack.ident.bj import bj
from ehatrack.ident.data import IOData
from ehatrack.ident.orders import make_orders, parse_orders
from ehatrack.ident.pem import armax, oe
from ehatrack.ident.result import IdentResult

__all__ = ["identify"]


def identify(data: IOData, method: str = "armax", orders=(3, 3, 1), **kw) -> IdentResult:
    """Estimate a model of the given structure and orders.

    Parameters
    ----------
    data : IOData
        Estimation data (not modified), detrended.
    method : {"armax", "arx", "oe", "bj"}, optional
        Model structure.
    orders : str, sequence or dict, optional
        ``"na,nb,nk"`` / ``(na, nb, nk)``, for ARMAX also ``(na, nb, nc, nk)``,
        for BJ ``(nb, nc, nd, nf, nk)`` (MATLAB's order), or a dict with keys
        ``na, nb, nk`` (and ``nc``, ``nd``; ``na`` is ``nf`` for OE and BJ).
    **kw
        Passed to the estimator (``closed_loop``, ``maxiter``, ``evaluate_fit``).

    Returns
    -------
    IdentResult
    """
    method = str(method).lower()
    if isinstance(orders, str):
        o = parse_orders(orders, method)
    elif isinstance(orders, dict):
        o = make_orders(method, orders["na"], orders["nb"], orders["nk"], nc=orders.get("nc"), nd=orders.get("nd"))
    else:
        given = list(orders)
        if len(given) == 3 and method != "bj":
            o = make_orders(method, given[0], given[1], given[2])
        elif len(given) == 4 and method == "armax":
            o = make_orders(method, given[0], given[1], given[3], nc=given[2])
        else:
            o = parse_orders(",".join(str(v) for v in given), method)
    if method == "arx":
        return arx(data, o["na"], o["nb"], o["nk"], **kw)
    if method == "oe":
        return oe(data, o["na"], o["nb"], o["nk"], **kw)
    if method == "bj":
        return bj(data, o["nb"], o["nc"], o["nd"], o["na"], o["nk"], **kw)
    return armax(data, o["na"], o["nb"], o["nc"], o["nk"], **kw)
