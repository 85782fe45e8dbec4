"""Engine checkpoints: a resumed run continues bitwise identically; bad files are refused."""

import numpy as np
import pytest

from tpmsflow.dem import CheckpointError, Material, Simulation
from tpmsflow.dem.scenes import draining_box


def fields(sim):
    ex = sim.exits()
    return [sim.pid, sim.x, sim.v, sim.w, sim.histf, sim.histw, ex["id"], ex["time"], ex["face"],
            np.array([sim.step, sim.rebuilds, sim.particle_steps, sim.n_inside])]


def test_resume_is_bitwise_identical(tmp_path):
    st, lo, hi = draining_box(6)
    mat = Material(cohesion=35e3)
    ref = Simulation(st, lo, hi, mat, dt=1e-6)
    ref.run(5000)
    assert ref.n_removed > 0  # the checkpoint must carry removed particles too

    sim = Simulation(st, lo, hi, mat, dt=1e-6)
    sim.run(2500)
    path = sim.save(tmp_path / "ckpt.npz", extra={"samples": np.arange(5.0)})
    del sim
    sim, extra = Simulation.load(path, material=mat)
    np.testing.assert_array_equal(extra["samples"], np.arange(5.0))
    sim.run(2500)
    for a, b in zip(fields(ref), fields(sim)):
        assert np.array_equal(a, b)


def test_corrupted_and_foreign_checkpoints_are_refused(tmp_path):
    st, lo, hi = draining_box(4)
    sim = Simulation(st, lo, hi, Material(), dt=1e-6)
    path = sim.save(tmp_path / "ckpt.npz")
    raw = path.read_bytes()
    bad = tmp_path / "truncated.npz"
    bad.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match="cannot read"):
        Simulation.load(bad)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, layout=np.asarray(999))
    with pytest.raises(CheckpointError, match="layout 999, this engine reads only layout 3"):
        Simulation.load(foreign)
