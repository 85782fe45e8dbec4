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
    with pytest.raises(CheckpointError, match="layout 999, this engine reads 2 and 3"):
        Simulation.load(foreign)


def test_layout_2_checkpoints_are_read_turned_around(tmp_path):
    """Checkpoints of layout 2 listed each free-free pair under its earlier particle; they load
    with the pairs turned around (springs negated, records carried, the same force units) and
    the run goes on as from a checkpoint of the current layout: bitwise the same."""
    from tpmsflow.dem.neighbors import transposed_half_list
    st, lo, hi = draining_box(6)
    mat = Material(cohesion=35e3)
    ref = Simulation(st, lo, hi, mat, dt=1e-6)
    ref.run(2500)
    path = ref.save(tmp_path / "ckpt.npz")
    with np.load(path) as z:
        data = dict(z)
    assert int(data["layout"]) == 3
    rec = (data["a__recf"],) if data["a__recf"].shape[0] == data["a_nbf"].size else ()
    assert rec  # the last step of a run block is recorded
    old = transposed_half_list(data["a_offf"], data["a_nbf"], data["a_histf"], *rec)
    assert np.all(np.repeat(np.arange(old[0].size - 1), np.diff(old[0])) < old[1])  # i < j
    data["a_offf"], data["a_nbf"], data["a_histf"], data["a__recf"] = old
    data["layout"] = np.asarray(2)
    old_path = tmp_path / "layout2.npz"
    np.savez(old_path, **data)
    sim, _ = Simulation.load(old_path, material=mat)
    for k in ("offf", "nbf", "histf", "_recf", "units"):
        assert np.array_equal(getattr(sim, k), getattr(ref, k)), k
    assert np.any(sim.histf != 0)
    c_ref, c_sim = ref.contacts(), sim.contacts()
    for k in c_ref:
        assert np.array_equal(c_ref[k], c_sim[k]), k
    ref.run(2500)
    sim.run(2500)
    for a, b in zip(fields(ref), fields(sim)):
        assert np.array_equal(a, b)
