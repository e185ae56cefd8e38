"""``ehatrack --help`` is instant: the CLI imports no heavy library until a command runs.

python-control alone costs more than a second to import (it pulls in scipy.signal,
scipy.stats and matplotlib.pyplot); the parser and every ``--help`` must need none
of them.  The times are measured by ``benchmarks/bench_startup.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("control", "scipy", "matplotlib", "numpy")

_PROBE = r"""
import contextlib, io, json, sys
import ehatrack.cli as cli

def commands(parser, prefix=()):
    import argparse
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,)
                yield from commands(sub, prefix + (name,))

parser = cli.build_parser()
after_parser = sorted(m for m in sys.modules if m.split(".")[0] in HEAVY)
paths = [()] + list(commands(parser))
for path in paths:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            cli.main([*path, "--help"])
        except SystemExit:
            pass
after_help = sorted(m for m in sys.modules if m.split(".")[0] in HEAVY)
print(json.dumps({"after_parser": after_parser, "after_help": after_help, "paths": [" ".join(p) for p in paths]}))
"""


def _probe() -> dict:
    code = f"HEAVY = {HEAVY!r}\n" + _PROBE
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_cli_and_every_help_import_no_heavy_library():
    doc = _probe()
    assert doc["after_parser"] == [], f"import ehatrack.cli pulled in {doc['after_parser'][:5]}"
    assert doc["after_help"] == [], f"a --help pulled in {doc['after_help'][:5]}"
    # the probe really walked the sub-commands (nested ones included)
    assert {"reproduce", "design dsmc", "twin calibrate", "identify"} <= set(doc["paths"])


def test_probe_detects_a_heavy_import():
    """The guard can fail: a module that imports numpy at its top is seen."""
    code = f"HEAVY = {HEAVY!r}\nimport ehatrack.jsonutil\n" + _PROBE
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "numpy" in json.loads(out.stdout)["after_parser"]
