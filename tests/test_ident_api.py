"""The public identification API is documented (numpydoc sections where there are parameters)."""

import inspect

import ehatrack.ident as ident


def test_every_public_name_has_a_docstring():
    for name in ident.__all__:
        obj = getattr(ident, name)
        doc = inspect.getdoc(obj)
        assert doc and len(doc) > 20, name
        if inspect.isfunction(obj) and len(inspect.signature(obj).parameters) > 1:
            assert "Parameters" in doc or "``" in doc, name
