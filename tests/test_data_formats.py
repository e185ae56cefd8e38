"""Data files as labs have them: ';' and decimal commas, MATLAB structs and v7.3 files, Parquet.

The CSV loader reads with pandas' C parser and falls back to the row-by-row reader, which
names the line and column of a bad cell; both must agree on every file (Hypothesis).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehatrack.cli import main
from ehatrack.errors import EhatrackError
from ehatrack.extras import MissingExtraError
from ehatrack.ident.data import _fast_table, _header, _slow_table, load_csv, load_data

T = np.arange(6) * 0.005
U = np.array([0.0, 1.5, -2.25, 3.125, 0.5, -1.0])
Y = np.array([10.0, 10.5, 11.75, 12.0, 12.5, 13.25])


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _euro(rows):
    return "\n".join(";".join(f"{v:g}".replace(".", ",") for v in row) for row in rows) + "\n"


def test_semicolons_and_decimal_commas_read_as_the_comma_file(tmp_path):
    plain = _write(
        tmp_path, "a.csv", "t,u,y\n" + "\n".join(f"{t:g},{u:g},{y:g}" for t, u, y in zip(T, U, Y, strict=True)) + "\n"
    )
    euro = _write(tmp_path, "b.csv", "# exported by the rig PC\nt;u;y\n" + _euro(zip(T, U, Y, strict=True)))
    a, b = load_data(plain), load_data(euro, delimiter=";", decimal=",")
    assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y) and a.ts == b.ts == pytest.approx(0.005)
    tab = _write(
        tmp_path, "c.tsv", "t\tu\ty\n" + "\n".join(f"{t}\t{u}\t{y}" for t, u, y in zip(T, U, Y, strict=True)) + "\n"
    )
    assert np.array_equal(load_csv(tab, delimiter="\t").y, Y)


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("t;u;y\n0;1,5;2\n0,005;x;3\n", "line 3, column 'u': 'x' is not a number"),
        ("t;u;y\n0;1,5;2\n0,005;;3\n", "line 3, column 'u' is empty"),
        ("t;u;y\n0;1,5;2\n0,005;1\n", "line 3 has 2 fields, the header 3"),
        ("t;u;y\n0;1,5;2\n0,005;1;2;4\n", "line 3 has 4 fields, the header 3"),
        ("t;u;y\n0;1.234,5;2\n0,005;1;2\n", "line 2, column 'u': '1.234,5' is not a number"),
        ("t;u;y\n", "a header but no data rows"),
        ("0;1;2\n0,005;1;2\n", "the first row must name the columns"),
        ("t;t;y\n0;1;2\n", "repeated column names"),
    ],
)
def test_bad_semicolon_files_say_where(tmp_path, text, fragment):
    with pytest.raises(EhatrackError) as err:
        load_csv(_write(tmp_path, "d.csv", text), delimiter=";", decimal=",")
    assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_semicolon_file_read_as_commas_names_the_option(tmp_path):
    p = _write(tmp_path, "d.csv", "t;u;y\n0;1,5;2\n")
    with pytest.raises(EhatrackError, match=r"separated by ';', not by ',': give the delimiter .*--delimiter ';'"):
        load_csv(p)


@pytest.mark.parametrize(
    "kw,fragment",
    [
        ({"delimiter": ",", "decimal": ","}, "cannot also separate"),
        ({"delimiter": "ab"}, "one character"),
        ({"delimiter": "x"}, "one character"),
        ({"decimal": ";"}, "'.' or ','"),
    ],
)
def test_bad_separators_are_refused(tmp_path, kw, fragment):
    with pytest.raises(EhatrackError, match=fragment):
        load_csv(_write(tmp_path, "d.csv", "t,u,y\n0,1,2\n"), **kw)


def test_separators_of_a_mat_file_are_refused(tmp_path):
    import scipy.io

    scipy.io.savemat(tmp_path / "m.mat", {"u": U, "y": Y, "Ts": 0.005})
    with pytest.raises(EhatrackError, match="CSV files only"):
        load_data(tmp_path / "m.mat", delimiter=";")


_CELL = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(lambda v: f"{v:g}"),
    st.integers(-1000, 1000).map(str),
    st.sampled_from(["", " ", "1_0", "1.5e", "0x10", "nan", "inf", '"2.5"', "1,5", "# c", "1e400", " 3 ", "+.5"]),
)


@settings(deadline=None)
@given(
    st.lists(st.lists(_CELL, min_size=1, max_size=4), min_size=1, max_size=6),
    st.sampled_from([(",", "."), (";", ","), (";", "."), ("\t", ".")]),
)
def test_the_fast_reader_agrees_with_the_row_reader(tmp_path_factory, rows, seps):
    """Where pandas reads a table, the row-by-row reader (the reference) reads the same numbers."""
    delimiter, decimal = seps
    body = "\n".join(delimiter.join(row) for row in rows) + "\n"
    raw = ("t" + delimiter + "u" + delimiter + "y\n" + body).encode()
    path = tmp_path_factory.mktemp("d") / "d.csv"
    header, offset = _header(raw, path, delimiter, decimal)
    fast = _fast_table(raw, header, offset, delimiter, decimal)
    try:
        slow = _slow_table(raw, path, header, delimiter, decimal)
    except EhatrackError:
        assert fast is None, (body, fast)
        return
    if fast is not None:
        assert np.array_equal(fast, slow, equal_nan=True), (body, fast, slow)


# --- MATLAB ----------------------------------------------------------------------------------------
def test_an_iddata_like_struct_is_read(tmp_path):
    import scipy.io

    scipy.io.savemat(tmp_path / "s.mat", {"data": {"u": U, "y": Y, "Ts": 0.005}, "note": "bench 3"})
    d = load_data(tmp_path / "s.mat")
    assert np.array_equal(d.u, U) and np.array_equal(d.y, Y) and d.ts == 0.005
    # get(iddata) names the signals InputData / OutputData; column vectors as MATLAB stores them
    scipy.io.savemat(tmp_path / "g.mat", {"z": {"InputData": U[:, None], "OutputData": Y[:, None], "Ts": 0.005}})
    assert np.array_equal(load_data(tmp_path / "g.mat").y, Y)
    scipy.io.savemat(tmp_path / "two.mat", {"a": {"u": U, "y": Y, "Ts": 0.005}, "b": {"u": U, "y": Y, "Ts": 0.01}})
    with pytest.raises(EhatrackError, match=r"several structs hold 'u' and 'y' \(a, b\)"):
        load_data(tmp_path / "two.mat")
    scipy.io.savemat(tmp_path / "other.mat", {"s": {"p": U, "q": Y}})
    with pytest.raises(EhatrackError, match=r"no signal vectors .* s \(struct with fields p, q\)"):
        load_data(tmp_path / "other.mat")


def _mat73(path, variables):
    """A MATLAB v7.3 file as MATLAB writes one: a 512-byte user block with the MAT header, then
    HDF5 with one dataset per variable (transposed, as MATLAB stores column-major arrays), its
    MATLAB_class attribute, and structs as groups."""
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value in variables.items():
            if isinstance(value, dict):
                g = f.create_group(name)
                g.attrs["MATLAB_class"] = np.bytes_("struct")
                for k, v in value.items():
                    ds = g.create_dataset(k, data=np.atleast_2d(v))
                    ds.attrs["MATLAB_class"] = np.bytes_("double")
            else:
                ds = f.create_dataset(name, data=np.atleast_2d(value))
                ds.attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as f:
        f.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Dec 21 12:00:00 2026 HDF5 schema 1.00 .")


def test_a_v73_mat_file_is_read_through_h5py(tmp_path):
    _mat73(tmp_path / "v.mat", {"u": U, "y": Y, "Ts": 0.005})
    d = load_data(tmp_path / "v.mat")
    assert np.array_equal(d.u, U) and np.array_equal(d.y, Y) and d.ts == 0.005
    _mat73(tmp_path / "s.mat", {"exp": {"u": U, "y": Y, "Ts": 0.005}})
    assert np.array_equal(load_data(tmp_path / "s.mat").u, U)


def test_a_v73_file_without_h5py_names_the_extra(tmp_path, monkeypatch):
    _mat73(tmp_path / "v.mat", {"u": U, "y": Y, "Ts": 0.005})
    monkeypatch.setitem(sys.modules, "h5py", None)  # as if not installed
    with pytest.raises(MissingExtraError, match=r"pip install 'ehatrack\[mat73\]'"):
        load_data(tmp_path / "v.mat")


# --- Parquet ---------------------------------------------------------------------------------------
def test_parquet_input(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    pd.DataFrame({"t": T, "u": U, "y": Y, "label": list("abcdef")}).to_parquet(tmp_path / "d.parquet")
    d = load_data(tmp_path / "d.parquet")
    assert np.array_equal(d.u, U) and d.ts == pytest.approx(0.005)
    pd.DataFrame({"t": pd.to_timedelta(T, unit="s"), "u": U, "y": Y}).to_parquet(tmp_path / "td.parquet")
    assert load_data(tmp_path / "td.parquet").ts == pytest.approx(0.005)
    (tmp_path / "bad.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(EhatrackError, match="not a readable Parquet file"):
        load_data(tmp_path / "bad.parquet")


def test_parquet_without_pyarrow_names_the_extra_at_the_cli(tmp_path, monkeypatch, capsys):
    (tmp_path / "d.parquet").write_bytes(b"PAR1")
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    assert main(["identify", str(tmp_path / "d.parquet"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'ehatrack[campaign]'" in err[0], err


def test_identify_reads_a_semicolon_file_like_the_comma_file(tmp_path, capsys):
    import json
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "examples" / "ident" / "oe_third_order.csv"
    euro = tmp_path / "semicolon.csv"
    euro.write_text(src.read_text().replace(",", ";").replace(".", ","))
    results = []
    for path, extra in ((src, []), (euro, ["--delimiter", ";", "--decimal", ","])):
        capsys.readouterr()
        assert main(["identify", str(path), "--out", str(tmp_path / path.stem), "--quiet", "--json", *extra]) == 0
        results.append(json.loads(capsys.readouterr().out))
    assert results[0]["model"] == results[1]["model"]
