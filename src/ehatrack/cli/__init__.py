"""The ``ehatrack`` command line.

Each sub-command is a module of this package with ``register(subparsers)``
(adds its parser and sets ``func``) and a ``run(args) -> int``.  Whatever
goes wrong ends in one line on stderr, never a traceback:

* bad input (:class:`~ehatrack.errors.EhatrackError`, unreadable files): what
  is wrong, exit code 2;
* anything else is a bug: one line that names the exception and where to
  report it, exit code 1.

A file read in an older layout (:class:`~ehatrack.fileformat.FileNote`) gives
one ``ehatrack: note:`` line on stderr per file.

``--debug`` (anywhere on the command line) or ``EHATRACK_DEBUG=1`` adds the
Python traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings

from ehatrack.errors import EhatrackError

#: Sub-command modules, in the order ``--help`` lists them.
_COMMANDS = (
    "reproduce",
    "design",
    "export",
    "fmu",
    "robustness",
    "variants",
    "campaign",
    "tune",
    "study",
    "run",
    "realtime",
    "twin",
    "identify",
    "schema",
)
#: Where unexpected errors should be reported.
REPORT_TO = "the ehatrack issue tracker"
#: Exit codes: bad input, and a bug.
EXIT_BAD_INPUT, EXIT_BUG = 2, 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="ehatrack", description="Two-degree-of-freedom robust position control of electro-hydraulic actuators."
    )
    from ehatrack import __version__

    parser.add_argument("--version", action="version", version=f"ehatrack {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="on an error, also print the Python traceback (anywhere on the line)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _take_debug(argv: list[str]) -> bool:
    """Remove every ``--debug`` before a ``--`` from ``argv``; True if there was one."""
    end = argv.index("--") if "--" in argv else len(argv)
    found = "--debug" in argv[:end]
    argv[:end] = [a for a in argv[:end] if a != "--debug"]
    return found


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror.lower()}"
    return exc.strerror or str(exc) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Entry point: parse ``argv``, run the sub-command; errors become one line and an exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        0 on success, 2 for bad input, 1 for an unexpected error (a bug),
        130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = _take_debug(argv) or os.environ.get("EHATRACK_DEBUG", "") not in ("", "0")
    with warnings.catch_warnings():
        _notes_as_lines()
        return _run(argv, debug)


def _notes_as_lines() -> None:
    """Show every :class:`~ehatrack.fileformat.FileNote` as one ``ehatrack: note:`` line."""
    from ehatrack.fileformat import FileNote

    others = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, FileNote):
            print(f"ehatrack: note: {_one_line(message)}", file=sys.stderr)
        else:
            others(message, category, filename, lineno, file, line)

    warnings.simplefilter("always", FileNote)
    warnings.showwarning = show


def _run(argv: list[str], debug: bool) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return EXIT_BAD_INPUT
        return int(args.func(args) or 0)
    except EhatrackError as exc:
        return _fail(f"ehatrack: error: {_one_line(exc)}", EXIT_BAD_INPUT, debug)
    except UnicodeError as exc:
        return _fail(f"ehatrack: error: a file is not UTF-8 text ({_one_line(exc)})", EXIT_BAD_INPUT, debug)
    except BrokenPipeError:
        # the reader of our output went away (`ehatrack ... | head`): nothing left to say
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keeps the interpreter's final flush quiet
        return EXIT_BUG
    except OSError as exc:
        return _fail(f"ehatrack: error: {_one_line(_os_message(exc))}", EXIT_BAD_INPUT, debug)
    except MemoryError:
        return _fail(
            "ehatrack: error: out of memory (a size in the input is too large for this machine)", EXIT_BAD_INPUT, debug
        )
    except KeyboardInterrupt:
        print("ehatrack: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        missing = _missing_extra(exc, argv)
        if missing is not None:
            return _fail(f"ehatrack: error: {missing}", EXIT_BAD_INPUT, debug)
        where = _where(exc)
        return _fail(
            f"ehatrack: internal error: {type(exc).__name__}: {_one_line(exc)[:300]}{where}. This is a bug: "
            f"please report it to {REPORT_TO} with the command line"
            + ("" if debug else " and the output of the same command with --debug"),
            EXIT_BUG,
            debug,
        )


def _missing_extra(exc: Exception, argv: list[str]):
    """The one-line error for an optional package this install left out (an extra), or None."""
    if not isinstance(exc, ModuleNotFoundError):
        return None
    from ehatrack.extras import missing_extra

    command = f"ehatrack {argv[0]}" if argv and not argv[0].startswith("-") else "ehatrack"
    return missing_extra(exc, command)


def _where(exc: BaseException) -> str:
    """`` (in module.function)`` of the innermost frame of ``exc`` inside ehatrack."""
    tb, last = exc.__traceback__, None
    while tb is not None:
        name = tb.tb_frame.f_globals.get("__name__", "")
        if name.startswith("ehatrack"):
            last = f"{name}.{tb.tb_frame.f_code.co_name}"
        tb = tb.tb_next
    return f" (in {last})" if last else ""


def _fail(message: str, code: int, debug: bool) -> int:
    if debug:
        import traceback

        traceback.print_exc()
    print(message, file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
