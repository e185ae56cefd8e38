"""The ``ehatrack`` command line.

Each sub-command is a module of this package with ``register(subparsers)``
(adds its parser and sets ``func``) and a ``run(args) -> int``.  Errors in the
user's input (:class:`~ehatrack.errors.EhatrackError`, unreadable files) are
printed as one line and give exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ehatrack.errors import EhatrackError

#: Sub-command modules, in the order ``--help`` lists them.
_COMMANDS = (
    "reproduce",
    "design",
    "export",
    "robustness",
    "variants",
    "campaign",
    "tune",
    "realtime",
    "twin",
    "identify",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="ehatrack", description="Two-degree-of-freedom robust position control of electro-hydraulic actuators."
    )
    from ehatrack import __version__

    parser.add_argument("--version", action="version", version=f"ehatrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point: parse ``argv``, run the sub-command, map errors to exit 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except EhatrackError as exc:
        print(f"ehatrack: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, UnicodeDecodeError) as exc:
        print(f"ehatrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ehatrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
