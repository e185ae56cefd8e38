"""The command-line reference (docs/cli.md), generated from the argument parser.

``python -m ehatrack.cli.reference docs/cli.md`` (``make docs``) rewrites the
part of the page between the two marker lines below with one section per
sub-command: its description and a table of every option (value, default,
help).  ``--check`` only compares, and ``tests/test_readme.py`` fails when the
page and the parser disagree -- an option added without a help text, or
without regenerating, cannot land.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["BEGIN", "END", "render", "update", "main"]

BEGIN = "<!-- cli-reference: generated from the argument parser by `make docs`; edit the help texts, not this -->"
END = "<!-- /cli-reference -->"


def _subcommands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield (*prefix, name), sub, helps.get(name)
                yield from _subcommands(sub, (*prefix, name))


def _cell(text) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _value(action: argparse.Action) -> str:
    if action.nargs == 0:
        return ""
    if action.choices:
        return " \\| ".join(f"`{c}`" for c in action.choices)
    if action.metavar:
        return _cell(action.metavar if isinstance(action.metavar, str) else " ".join(action.metavar))
    if action.type is not None and getattr(action.type, "__name__", "") in ("int", "float"):
        return "N" if action.type is int else "NUM"
    if action.type is Path or getattr(action.type, "__name__", "") == "Path":
        return "PATH"
    return action.dest.upper()


def _default(action: argparse.Action) -> str:
    d = action.default
    if d is None or d is False or d == argparse.SUPPRESS or action.nargs == 0:
        return ""
    return f"`{d}`"


def _table(parser: argparse.ArgumentParser) -> list[str]:
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        name = ", ".join(f"`{o}`" for o in action.option_strings) if action.option_strings else f"`{action.dest}`"
        if action.required and action.option_strings:
            name += " (required)"
        rows.append(f"| {name} | {_value(action)} | {_default(action)} | {_cell(action.help or '')} |")
    for group in parser._mutually_exclusive_groups:
        names = " / ".join(a.option_strings[0] for a in group._group_actions)
        rows.append(f"| one of {names}{' (required)' if group.required else ''} | | | |")
    if not rows:
        return []
    return ["| option | value | default | what it does |", "|---|---|---|---|", *rows]


def render(parser: argparse.ArgumentParser) -> str:
    """The reference: for every sub-command (nested ones too) its description and options.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        ``ehatrack.cli.build_parser()``.
    """
    out = [BEGIN, ""]
    for path, sub, help_text in [((), parser, None), *_subcommands(parser)]:
        out += [f"### `{' '.join((parser.prog, *path))}`", ""]
        desc = sub.description or help_text or ""
        if desc:
            out += [_cell(desc), ""]
        table = _table(sub)
        if table:
            out += [*table, ""]
    out.append(END)
    return "\n".join(out)


def update(text: str, parser: argparse.ArgumentParser) -> str:
    """``text`` (docs/cli.md) with its reference block replaced by :func:`render`."""
    if BEGIN not in text or END not in text:
        raise ValueError("the page has no cli-reference markers")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + render(parser) + tail


def main(argv: list[str] | None = None) -> int:
    """``python -m ehatrack.cli.reference [--check] docs/cli.md``."""
    from ehatrack.cli import build_parser

    ap = argparse.ArgumentParser(prog="python -m ehatrack.cli.reference", description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path, help="the page to update (docs/cli.md)")
    ap.add_argument("--check", action="store_true", help="only report whether it is up to date (exit 1 if not)")
    args = ap.parse_args(argv)
    text = args.page.read_text()
    new = update(text, build_parser())
    if args.check:
        if new != text:
            print(f"{args.page}: the command-line reference is out of date: run `make docs`", file=sys.stderr)
            return 1
        return 0
    if new != text:
        args.page.write_text(new)
        print(f"updated the command-line reference in {args.page}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
