"""Twin parameter files: defaults, round trip, and clear errors for bad files."""

import subprocess
import sys

import pytest

from ehatrack.errors import EhatrackError
from ehatrack.twin import TwinPlant, default_params, load_params, save_params
from ehatrack.twin.params import SCHEMA


def _write_with(tmp_path, params, section=None, key=None, value=None, drop=None, extra=None):
    d = params.to_dict()
    if drop:
        del d[SCHEMA[drop].section][drop]
    if key:
        d[section][key] = value
    if extra:
        d[extra[0]] = extra[1]
    path = tmp_path / "p.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(d))
    return path


def test_default_is_the_paper_bench():
    p = default_params()
    assert (p.bore_mm, p.rod_mm, p.stroke_mm, p.supply_bar, p.sample_time_s) == (63, 30, 300, 80, 0.005)
    assert p.area_a_m2 == pytest.approx(3.117e-3, rel=1e-3)
    assert p.area_b_m2 == pytest.approx(2.410e-3, rel=1e-3)


def test_round_trip(tmp_path):
    p = default_params().replace(mass_kg=35.0, seed=99)
    q = load_params(save_params(p, tmp_path / "x.toml", comment="test"))
    assert q == p


@pytest.mark.parametrize(
    "key,value,words",
    [
        ("bulk_modulus_mpa", -5.0, "bulk_modulus_mpa must be positive"),
        ("coulomb_n", -1.0, "coulomb_n must not be negative"),
        ("mass_kg", float("nan"), "mass_kg must be finite"),
        ("supply_bar", float("inf"), "supply_bar must be finite"),
        ("rod_mm", 63.0, "rod_mm (63.0) must be smaller than bore_mm"),
        ("tank_bar", 80.0, "supply_bar (80.0) must exceed tank_bar"),
        ("delay_s", 0.01, "delay_s (0.01) must not exceed sample_time_s"),
        ("static_n", 10.0, "static_n (10.0) must be at least coulomb_n"),
        ("substeps", 2.5, "substeps must be an integer"),
        ("damping", "high", "damping must be a number"),
    ],
)
def test_bad_values_name_the_key(tmp_path, key, value, words):
    path = _write_with(tmp_path, default_params(), SCHEMA[key].section, key, value)
    with pytest.raises(EhatrackError, match=words.replace("(", r"\(").replace(")", r"\)")):
        load_params(path)


def test_missing_unknown_misplaced(tmp_path):
    p = default_params()
    with pytest.raises(EhatrackError, match=r"missing key \[load\] mass_kg"):
        load_params(_write_with(tmp_path, p, drop="mass_kg"))
    with pytest.raises(EhatrackError, match=r"unknown key \[valve\] colour"):
        load_params(_write_with(tmp_path, p, "valve", "colour", 1.0))
    with pytest.raises(EhatrackError, match=r"unknown table \[pump\]"):
        load_params(_write_with(tmp_path, p, extra=("pump", {"x": 1})))
    with pytest.raises(EhatrackError, match=r"mass_kg belongs in \[load\]"):
        load_params(_write_with(tmp_path, p, "valve", "mass_kg", 3.0))


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[valve\nx = ")
    with pytest.raises(EhatrackError, match="not a valid TOML file"):
        load_params(bad)
    with pytest.raises(EhatrackError, match="no such twin parameter file"):
        load_params(tmp_path / "nope.toml")


def test_replace_validates_and_plant_rejects_non_params():
    with pytest.raises(EhatrackError, match="unknown twin parameter"):
        default_params().replace(massa=1.0)
    with pytest.raises(EhatrackError, match="must be positive"):
        default_params().replace(mass_kg=0.0)
    with pytest.raises(EhatrackError, match="needs TwinParams"):
        TwinPlant({"mass_kg": 20})


def test_cli_bad_file_exit_2_without_traceback(tmp_path):
    path = _write_with(tmp_path, default_params(), "cylinder", "rod_mm", 70.0)
    proc = subprocess.run(
        [sys.executable, "-m", "ehatrack", "twin", "check", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "rod_mm" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "ehatrack",
            "twin",
            "calibrate",
            "--params",
            str(tmp_path / "missing.toml"),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
