"""Damaged intermediates (issue 31.4): a truncated, bit-flipped, NaN-holding or wrong-L NetCDF is
named with what is wrong and what to do, set aside as <name>.corrupt (never deleted) so that its
producer runs again, and a file that passed is not read again until it changes."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from tpmsflow import integrity, io

D = 4.5e-5


def cell(n=200, L_over_d=12, nan=False):
    rng = np.random.default_rng(1)
    pos = rng.uniform(-0.5, 0.5, (n, 3)) * L_over_d * D
    if nan:
        pos[7, 1] = np.nan
    return xr.Dataset({"position": (("particle", "axis"), pos), "radius": ("particle", np.full(n, D / 2)),
                       "kind": ("particle", (np.arange(n) % 2).astype(np.int8))},
                      attrs={"L": L_over_d * D, "d": D})


@pytest.fixture
def results(tmp_path):
    cells = tmp_path / "results" / "cells"
    io.write_netcdf(cell(), cells / "schwarz_p_L12_seed1_level_set.nc")
    return tmp_path


def test_a_sound_file_passes(results):
    assert integrity.problem(results / "results/cells/schwarz_p_L12_seed1_level_set.nc", "cell", d=D) is None


def flip_in_data(path):
    raw = bytearray(path.read_bytes())
    with xr.open_dataset(path) as ds:
        needle = np.ascontiguousarray(ds["position"].values).tobytes()[:64]
    i = raw.find(needle)
    assert i > 0
    raw[i + 200] ^= 0x10  # one bit of one coordinate: a plausible number, wrong
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("damage,words", [
    ("truncate", "cannot be read"),
    ("flip", "cannot be read"),  # the Fletcher-32 checksum catches it
    ("nan", "non-finite"),
    ("other_L", "name says L/d = 12"),
    ("not_a_cell", "lacks the variable(s) kind"),
])
def test_damage_is_named(results, damage, words):
    path = results / "results/cells/schwarz_p_L12_seed1_level_set.nc"
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "flip":
        flip_in_data(path)
    elif damage == "nan":
        io.write_netcdf(cell(nan=True), path)
    elif damage == "other_L":
        io.write_netcdf(cell(L_over_d=20), path)
    elif damage == "not_a_cell":
        io.write_netcdf(cell().drop_vars("kind"), path)
    assert words in integrity.problem(path, "cell", d=D)
    with pytest.raises(integrity.DamagedInputError) as err:
        integrity.read_input(path, "cell", d=D)
    msg = str(err.value)
    assert str(path) in msg and words in msg and "run snakemake again" in msg


def test_damaged_files_are_set_aside_not_deleted(results):
    path = results / "results/cells/schwarz_p_L12_seed1_level_set.nc"
    good = results / "results/runs/x.nc"
    io.write_netcdf(xr.Dataset({"retention": ("time", [1.0, 0.5]), "n_inside": ("time", [2, 1]),
                                "n_evacuated": ("time", [0, 1])},
                               coords={"time": [0.0, 1.0], "t_star": ("time", [0.0, 0.1])}), good)
    path.write_bytes(path.read_bytes()[:1000])
    truncated = path.read_bytes()
    logs = []
    # a dry run reports, and moves nothing
    assert integrity.set_aside_damaged(results, d=D, dryrun=True, log=logs.append) == [path]
    assert path.exists() and "a real run moves it" in logs[0]
    logs.clear()
    assert integrity.set_aside_damaged(results, d=D, log=logs.append) == [path]
    assert not path.exists()
    assert (path.parent / (path.name + ".corrupt")).read_bytes() == truncated
    assert str(path) in logs[0] and "cannot be read" in logs[0] and "runs again" in logs[0]
    assert good.exists()
    # nothing damaged left; the sound file is not read again while unchanged
    assert integrity.set_aside_damaged(results, d=D, log=logs.append) == []
    assert "results/runs/x.nc" in (results / integrity.CACHE).read_text()


def test_a_file_changed_after_its_check_is_checked_again(results):
    path = results / "results/cells/schwarz_p_L12_seed1_level_set.nc"
    assert integrity.set_aside_damaged(results, d=D) == []
    io.write_netcdf(cell(nan=True), path)  # new size/inode: checked again
    assert integrity.set_aside_damaged(results, d=D, log=lambda m: None) == [path]


def test_kind_from_folder():
    from pathlib import Path

    assert integrity.kind_of(Path("packings/L12_seed1.nc")) == "packing"
    assert integrity.kind_of(Path("paper/cells/a.nc")) == "cell"
    assert integrity.kind_of(Path("speed_vs_error/runs/dt2us/a.nc")) == "run"
    assert integrity.kind_of(Path("retention.nc")) is None
