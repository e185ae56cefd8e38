"""Model orders: parsing, validation and the data-size check.

Orders are ``na, nb, nk`` for ARX and OE (``na`` is the order ``nf`` of
the OE denominator), ``na, nb, nc, nk`` for ARMAX (``nc = na`` if only
three numbers are given) and ``nb, nc, nd, nf, nk`` for Box–Jenkins
(MATLAB's order of ``bj``; stored with ``na = nf``).  ``nb`` counts
numerator parameters and ``nk >= 1`` is the input delay in samples, so that
``G = q^-nk B(q)/A(q)`` is strictly proper as the design code requires.
Every orders dict has the keys ``na, nb, nc, nd, nk``.
"""

from __future__ import annotations

from ehatrack.errors import EhatrackError

__all__ = ["METHODS", "ORDER_SYNTAX", "make_orders", "parse_orders", "n_params", "check_samples"]

#: Estimation methods.
METHODS = ("arx", "armax", "oe", "bj")


def make_orders(method: str, na: int, nb: int, nk: int, nc: int | None = None, nd: int | None = None) -> dict:
    """Validated orders as a dict ``{na, nb, nc, nd, nk}``.

    Raises
    ------
    EhatrackError
        For an unknown method, non-integer or negative orders, ``nb < 1``,
        ``nk < 1`` or a denominator of order 0 where one is needed.
    """
    method = str(method).lower()
    if method not in METHODS:
        raise EhatrackError(f"unknown method '{method}' (use one of {', '.join(METHODS)})")
    nc = na if (nc is None and method == "armax") else (nc or 0)
    vals = {"na": na, "nb": nb, "nc": nc, "nd": nd or 0, "nk": nk}
    for k, v in vals.items():
        if isinstance(v, bool) or int(v) != v:
            raise EhatrackError(f"the order {k} must be an integer, got {v!r}")
        vals[k] = int(v)
    if min(vals.values()) < 0:
        raise EhatrackError(f"orders must not be negative, got {vals}")
    if vals["nb"] < 1:
        raise EhatrackError("nb must be at least 1: a model without numerator has no input effect")
    if vals["nk"] < 1:
        raise EhatrackError(
            "nk must be at least 1: ehatrack needs a strictly proper model (one sample or more of delay from u to y)"
        )
    if method in ("oe", "armax") and vals["na"] < 1:
        raise EhatrackError(f"{method.upper()} needs a denominator order of at least 1")
    if method not in ("armax", "bj") and vals["nc"]:
        raise EhatrackError(f"{method.upper()} has no noise numerator C; nc must be 0")
    if method != "bj" and vals["nd"]:
        raise EhatrackError(f"{method.upper()} has no noise denominator D; nd must be 0")
    if max(vals.values()) > 50:
        raise EhatrackError(f"orders above 50 are not supported, got {vals}")
    return vals


#: How each method's orders are written.
ORDER_SYNTAX = {"arx": "na,nb,nk", "oe": "nf,nb,nk", "armax": "na,nb,nk or na,nb,nc,nk", "bj": "nb,nc,nd,nf,nk"}


def parse_orders(text: str, method: str) -> dict:
    """Orders from text: ``"3,3,1"``; ``"3,3,3,1"`` = na,nb,nc,nk for ARMAX; ``"3,2,2,3,1"`` = nb,nc,nd,nf,nk for BJ."""
    parts = [p.strip() for p in str(text).replace(" ", ",").split(",") if p.strip()]
    try:
        nums = [int(p) for p in parts]
    except ValueError:
        raise EhatrackError(f"orders must be integers like 3,3,1, got '{text}'") from None
    method = str(method).lower()
    if method == "bj":
        if len(nums) == 5:
            nb, nc, nd, nf, nk = nums
            return make_orders(method, nf, nb, nk, nc=nc, nd=nd)
    elif len(nums) == 3:
        return make_orders(method, nums[0], nums[1], nums[2])
    elif len(nums) == 4 and method == "armax":
        return make_orders(method, nums[0], nums[1], nums[3], nc=nums[2])
    if method not in ORDER_SYNTAX:
        make_orders(method, 1, 1, 1)  # raises: unknown method
    raise EhatrackError(f"orders for {method.upper()} are {ORDER_SYNTAX[method]}, got '{text}'")


def n_params(orders: dict) -> int:
    """Number d of estimated parameters."""
    return orders["na"] + orders["nb"] + orders["nc"] + orders.get("nd", 0)


def check_samples(n: int, orders: dict) -> tuple[int, int]:
    """Check there are enough samples and return ``(n0, d)``.

    ``n0 = max(na, nb + nk - 1, nc, nd)`` leading samples are initial conditions;
    at least ``2 d + 1`` must remain so that the residuals keep more degrees
    of freedom than the parameters.
    """
    n0 = max(orders["na"], orders["nb"] + orders["nk"] - 1, orders["nc"], orders.get("nd", 0))
    d = n_params(orders)
    need = n0 + 2 * d + 1
    if n < need:
        raise EhatrackError(
            f"too few samples: {n} given, a model with {d} parameters and {n0} initial samples needs at least {need}"
        )
    return n0, d
