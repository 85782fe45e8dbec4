"""Files written whole or not at all, readable by whom the umask says (issue 31.2): results,
checkpoints and dumps get mode 0666 less the umask (mkstemp's 0600 before); a write that fails
(a full disk, simulated by a file-size limit) leaves nothing under the name and the previous file
intact, with an error naming the file."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tpmsflow import atomic, dumps, io

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(params=[0o022, 0o027, 0o002], ids=["022", "027", "002"])
def umask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_umask_is_read_without_changing_it(umask):
    assert atomic.umask() == umask
    assert atomic.umask() == umask


def test_netcdf_results_get_the_umask_mode(tmp_path, umask):
    out = io.write_netcdf(xr.Dataset({"a": ("x", np.arange(3.0))}), tmp_path / "r.nc")
    assert mode(out) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["r.nc"]


def test_checkpoints_get_the_umask_mode(tmp_path, umask):
    from tpmsflow.dem import Material, Simulation
    from tpmsflow.dem.scenes import draining_box

    st, lo, hi = draining_box(3)
    path = Simulation(st, lo, hi, Material(), dt=1e-6).save(tmp_path / "c.npz")
    assert mode(path) == 0o666 & ~umask


def test_dumps_get_the_umask_mode(tmp_path, umask):
    dumps._atomic_write(tmp_path / "d.xyz", "1\n\n")
    assert mode(tmp_path / "d.xyz") == 0o666 & ~umask


def test_full_disk_leaves_the_previous_file_and_names_the_target(tmp_path):
    """RLIMIT_FSIZE makes writes past 64 kB fail with EFBIG, as a full disk fails them with ENOSPC."""
    target = tmp_path / "run.nc"
    io.write_netcdf(xr.Dataset({"a": ("x", np.arange(3.0))}), target)
    before = target.read_bytes()
    code = textwrap.dedent(f"""
        import resource, signal, sys
        import numpy as np, xarray as xr
        from tpmsflow import io
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))
        try:
            io.write_netcdf(xr.Dataset({{"b": ("x", np.random.default_rng(0).random(200000))}}), {str(target)!r})
        except OSError as exc:
            print("ERROR", exc)
            sys.exit(3)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert f"could not write {target}" in proc.stdout and "previous file there is unchanged" in proc.stdout
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.nc"], "a temporary file was left behind"


def test_a_file_read_back_is_written_again_with_checksums(tmp_path):
    """A Dataset loaded from a written file carries encodings of where it came from (source,
    chunks, 'coordinates'); writing it (or a concatenation of such) again works and keeps the
    Fletcher-32 checksums (aggregation does exactly this)."""
    ds = xr.Dataset({"a": ("t", np.arange(3.0)), "n": ("t", np.arange(3))},
                    coords={"t": [0.0, 1.0, 2.0], "t_star": ("t", [0.0, 0.1, 0.2]), "g": ((), "x")})
    io.write_netcdf(ds, tmp_path / "one.nc")
    with xr.open_dataset(tmp_path / "one.nc") as back:
        back = back.load()
    assert back["a"].encoding["fletcher32"] and "coordinates" in back["a"].encoding
    io.write_netcdf(xr.concat([back, back], "t"), tmp_path / "two.nc")
    with xr.open_dataset(tmp_path / "two.nc") as two:
        assert two["a"].encoding["fletcher32"] and two.sizes["t"] == 6
