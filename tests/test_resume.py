"""Checkpoint/resume of a discharge run (issue 7): a run killed mid-way (SIGTERM or SIGKILL) and
restarted gives outputs identical to an uninterrupted run's; foreign checkpoints are refused."""

import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tpmsflow import tpms
from tpmsflow.discharge import run_discharge
from tpmsflow.packing import make_packing

#: data variables that legitimately differ between an interrupted and an uninterrupted run
WALL_CLOCK = ["wall_time", "particle_steps_per_s", "elapsed_wall_time"]


@pytest.fixture(scope="module")
def cell_file(tmp_path_factory, settings_for):
    s = settings_for()
    pack = make_packing(s.L, d=s.d, seed=3)
    cell = tpms.carve(pack, "schwarz_p", rule="level_set")
    path = tmp_path_factory.mktemp("cell") / "cell.nc"
    cell.to_netcdf(path)
    return path


def strip(ds):
    """Without wall-clock variables and global (provenance) attributes."""
    out = ds.drop_vars(WALL_CLOCK)
    out.attrs = {}
    return out


def load(path):
    with xr.open_dataset(path) as ds:
        return ds.load()


def run_child(settings_for, cell_file, out, ckpt, interval):
    """The k_c = 35 kJ m-3 run of the ``settings_for`` fixture's settings in a child process (to
    be killed). The settings reach it as a pickle beside ``out``, so the child imports the
    package only, not this test module."""
    settings = Path(out).with_suffix(".settings.pkl")
    settings.write_bytes(pickle.dumps(settings_for()))
    code = (
        "import pickle, xarray as xr; from tpmsflow.discharge import run_discharge;"
        "s = pickle.loads(open(%r, 'rb').read());"
        "cell = xr.open_dataset(%r).load();"
        "ds = run_discharge(cell, s, 35e3, log=lambda m: print(m, flush=True),"
        " checkpoint=%r, checkpoint_interval=%r);"
        "ds.to_netcdf(%r)" % (str(settings), str(cell_file), str(ckpt), interval, str(out))
    )
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_killed_run_resumes_identically(cell_file, tmp_path, sig, settings_for):
    cell = load(cell_file)
    ref = run_discharge(cell, settings_for(), 35e3, log=lambda m: None)

    ckpt, out = tmp_path / "run.ckpt.npz", tmp_path / "run.nc"
    proc = run_child(settings_for, cell_file, out, ckpt, interval=0.0)  # checkpoint at every callback
    deadline = time.time() + 240
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.5)
    assert proc.poll() is None, "the child finished before it could be interrupted"
    os.kill(proc.pid, sig)
    text = proc.communicate(timeout=120)[0]
    if sig in (signal.SIGTERM, signal.SIGINT):  # Ctrl-C checkpoints like a scheduler's SIGTERM
        assert proc.returncode == 128 + sig, text
        assert f"{signal.Signals(sig).name} received: checkpoint written" in text
    assert not out.exists() and ckpt.exists()
    # a save killed mid-way leaves a hidden temporary file; the resume removes it
    (tmp_path / f".{ckpt.name}.abc123.tmp").write_bytes(b"half a checkpoint")

    logs = []
    ds = run_discharge(cell, settings_for(), 35e3, log=logs.append, checkpoint=ckpt)
    assert any("resumed from checkpoint" in line for line in logs)
    assert ds.attrs["resumed_from_checkpoint"] == 1
    assert not ckpt.exists()  # removed once the run is complete
    assert not list(tmp_path.glob(".*.tmp"))
    assert any("unfinished checkpoint write" in line for line in logs)
    xr.testing.assert_identical(strip(ds), strip(ref))


def test_foreign_and_corrupted_checkpoints_start_over(cell_file, tmp_path, settings_for):
    cell = load(cell_file)
    s = settings_for()
    s = s.replace(duration=0.2 * s.duration)
    ckpt = tmp_path / "c.npz"
    # a checkpoint of k_c = 0 is refused by the k_c = 35 kJ m-3 run
    logs = []
    proc = run_child(settings_for, cell_file, tmp_path / "x.nc", ckpt, 0.0)
    while not ckpt.exists() and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    ref = run_discharge(cell, s, 0.0, log=lambda m: None)
    ds = run_discharge(cell, s, 0.0, log=logs.append, checkpoint=ckpt)
    assert any("refusing checkpoint" in m and "another run" in m for m in logs)
    xr.testing.assert_identical(strip(ds), strip(ref))
    # a truncated file is refused too
    ckpt.write_bytes(b"PK\x03\x04 not a checkpoint")
    logs.clear()
    ds = run_discharge(cell, s, 0.0, log=logs.append, checkpoint=ckpt)
    assert any("refusing checkpoint" in m and "cannot read" in m for m in logs)
    assert not ckpt.exists()
    # set aside, not deleted (a checkpoint refused after a config changed and back is not lost)
    kept = ckpt.with_name(ckpt.name + ".refused")
    assert kept.read_bytes() == b"PK\x03\x04 not a checkpoint"
    assert any(f"kept as {kept}" in m for m in logs)


def test_particle_dumps(cell_file, tmp_path, settings_for):
    """Optional dumps: shell once, powder every N samples, in .vtu and extended .xyz, with id,
    kind, radius, velocity and force magnitude; counts match the run's inside + flagged."""
    import xml.etree.ElementTree as ET

    cell = load(cell_file)
    s = settings_for()
    s = s.replace(duration=0.3, dump_every_samples=2)
    ds = run_discharge(cell, s, 0.0, log=lambda m: None, dump_dir=tmp_path / "dumps")
    files = sorted((tmp_path / "dumps").glob("powder_*.xyz"))
    assert len(files) == (ds.sizes["time"] + 1) // 2
    assert (tmp_path / "dumps" / "shell.vtu").exists()
    n_shell = int(ds["n_shell"])
    lines = (tmp_path / "dumps" / "shell.xyz").read_text().splitlines()
    assert int(lines[0]) == n_shell and "Properties=id:I:1:kind:I:1:radius:R:1:pos:R:3" in lines[1]
    first = files[0].read_text().splitlines()
    assert int(first[0]) == int(ds["n_powder_initial"])
    row = first[2].split()
    assert len(row) == 10 and row[1] == "0"
    root = ET.parse(str(files[-1]).replace(".xyz", ".vtu")).getroot()
    piece = root.find("UnstructuredGrid/Piece")
    names = {a.get("Name") for a in piece.find("PointData")}
    assert names == {"id", "kind", "radius", "velocity", "force"}
    assert int(piece.get("NumberOfPoints")) >= int(ds["n_inside"][-1])


def test_checkpoint_of_another_code_revision_resumes_with_a_note(cell_file, tmp_path, settings_for):
    """Same layout, cell, settings and k_c, written by another code revision: resumed (the
    layout is the contract), the log says so and the run file records the revision."""
    cell = load(cell_file)
    ckpt = tmp_path / "c.npz"
    proc = run_child(settings_for, cell_file, tmp_path / "x.nc", ckpt, 0.0)
    while not ckpt.exists() and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.kill()
    proc.wait()
    with np.load(ckpt) as z:
        data = dict(z)
    assert "x_git_revision" in data
    data["x_git_revision"] = np.asarray("0123456789ab-elsewhere")
    np.savez(ckpt, **data)
    logs = []
    ds = run_discharge(cell, settings_for(), 35e3, log=logs.append, checkpoint=ckpt)
    assert any("written by code revision 0123456789ab-elsewhere" in m for m in logs), logs
    assert ds.attrs["checkpoint_git_revision"] == "0123456789ab-elsewhere"
