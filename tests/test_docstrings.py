"""Every public name of the package is documented (numpydoc sections where there are parameters)."""

import importlib
import inspect
import pkgutil

import pytest

import ehatrack

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(ehatrack.__path__, "ehatrack.")
    if not m.name.split(".")[-1].startswith("_") and ".cli" not in m.name
)


@pytest.mark.parametrize("modname", MODULES)
def test_public_names_have_docstrings(modname):
    mod = importlib.import_module(modname)
    assert inspect.getdoc(mod), f"{modname} has no module docstring"
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        doc = inspect.getdoc(obj)
        assert doc and len(doc) > 15, f"{modname}.{name} is undocumented"
        if inspect.isfunction(obj):
            params = [p for p in inspect.signature(obj).parameters if p not in ("self",)]
            if len(params) > 2:
                assert "Parameters" in doc or "``" in doc, f"{modname}.{name}: document its parameters"
