"""``benchmarks/step_cost.py --springs`` and ``--state`` time the force kernel with the springs,
or the particles' state, held in other layouts than the engine's; the timings only mean
something if every layout computes the same contacts. Checked here on a small cohesive bed in
contact: float64 spring layouts and every state layout give the engine's forces, torques and
springs bitwise, float32 springs agree to their rounding."""

import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import step_cost  # noqa: E402
from scenes import settling_pack  # noqa: E402

from tpmsflow.dem import Material, Simulation  # noqa: E402


@pytest.fixture(scope="module")
def bed():
    st, lo, hi = settling_pack(600, seed=3)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6, n_threads=1)
    sim.run(6000)  # fallen onto the floor (no contact before ~2000 steps): ~1800 springs
    return sim


def _forces_with(sim, hist):
    """(f, t, springs after) of one force evaluation from the bed's state with free-free springs
    ``hist``; the bed's own arrays are left as they were."""
    engine = sim.histf
    with step_cost.restored(sim):
        sim.histf = hist
        try:
            sim.f[...] = 0.0
            sim.t[...] = 0.0
            step_cost._range_forces(sim, sim.units, sim.uwork)
            return sim.f.copy(), sim.t.copy(), np.array(hist[:, :3], np.float64)
        finally:
            sim.histf = engine


def test_spring_layouts_compute_the_same_contacts(bed):
    sim = bed
    springs = sim.histf[np.any(sim.histf != 0.0, axis=1)]
    assert springs.shape[0] > sim.n_free  # a bed in contact: > 1 sliding spring per particle
    f0, t0, h0 = _forces_with(sim, sim.histf.copy())
    assert np.abs(f0).max() > 0 and np.abs(h0).max() > 0
    fscale = np.abs(f0).max()
    tscale = np.abs(t0).max()
    hscale = np.abs(h0).max()
    for name, (dtype, cols) in step_cost.SPRING_LAYOUTS.items():
        hist = step_cost.spring_layout(sim.histf, dtype, cols)
        assert hist.shape == (sim.histf.shape[0], cols) and hist.dtype == dtype
        f, t, h = _forces_with(sim, hist)
        if dtype == np.float64:
            assert np.array_equal(f, f0) and np.array_equal(t, t0) and np.array_equal(h, h0), name
            if cols > 3:
                assert not hist[:, 3:].any(), name  # the padding is never written
        else:
            # float32 springs: the tangential force carries their rounding (~6e-8 relative)
            assert np.abs(f - f0).max() <= 1e-5 * fscale, name
            assert np.abs(t - t0).max() <= 1e-5 * tscale, name
            assert np.abs(h - h0).max() <= 1e-5 * hscale, name
            assert not np.array_equal(h, h0), name  # float32 really held the springs


def test_spring_layout_refuses_too_few_columns():
    with pytest.raises(ValueError, match="needs >= 3 columns, got 2"):
        step_cost.spring_layout(np.zeros((4, 3)), np.float64, 2)


def _forces_in(sim, arrays):
    """(f, t, springs after) of one force evaluation from the bed's state held as ``arrays``
    (``step_cost.state_layout``); the bed's own arrays are left as they were."""
    with step_cost.restored(sim), step_cost.state_in(sim, arrays):
        with step_cost.restored(sim):  # the layout's own sums too
            sim.f[...] = 0.0
            sim.t[...] = 0.0
            step_cost._range_forces(sim, sim.units, sim.uwork)
            return sim.f.copy(), sim.t.copy(), sim.histf.copy()


def test_state_layouts_compute_the_same_contacts(bed):
    """``--state`` times one kernel on the state in other layouts: it must see the same bed."""
    sim = bed
    f0, t0, h0 = _forces_in(sim, step_cost.state_layout(sim, None))
    assert np.abs(f0).max() > 0 and np.abs(h0).max() > 0
    for name, kind in step_cost.STATE_LAYOUTS.items():
        arrays = step_cost.state_layout(sim, kind)
        for k in step_cost.STATE_NAMES:
            got, own = arrays[k], getattr(sim, k)
            assert np.array_equal(got[:, :3] if got.ndim == 2 else got, own), (name, k)
            assert got.flags.c_contiguous and got.dtype == own.dtype, (name, k)
            if kind is not None:
                assert not np.shares_memory(got, own), (name, k)
        if isinstance(kind, tuple):  # a particle's vectors of a group really lie side by side
            for width, names in kind:
                base = arrays[names[0]].ctypes.data
                for k, name in enumerate(names):
                    assert arrays[name].ctypes.data == base + 24 * k, (name, names)
                    assert arrays[name].strides[0] == 8 * width, (name, names)
        f, t, h = _forces_in(sim, arrays)
        got = (f[:, :3], t[:, :3], h)
        assert all(np.array_equal(g, r) for g, r in zip(got, (f0, t0, h0))), name
    assert sim.x.shape == (sim.n_free, 3)  # the bed holds its own arrays again


def test_state_layout_refuses_rows_too_narrow(bed):
    with pytest.raises(ValueError, match="a row of 5 float64 cannot hold 2 vectors"):
        step_cost.state_layout(bed, ((5, ("v", "w")),))


def test_lists_turned_around_compute_the_same_physics(bed, tmp_path):
    """``--lists`` times the engine against a copy whose half list is turned around after every
    rebuild (each pair under its earlier particle): the same contacts and forces, summed in
    another order, through rebuilds that carry the springs over."""
    sim = bed
    path = sim.save(tmp_path / "bed.npz")
    ref, _ = Simulation.load(path, sim.material, sim.wall_material, 1)
    early, _ = step_cost.EarlierLists.load(path, sim.material, sim.wall_material, 1)
    early._flip()
    rows = np.repeat(np.arange(early.n_free), np.diff(early.offf))
    assert np.all(rows < early.nbf) and early.nbf.size == ref.nbf.size  # under the earlier one
    assert np.all(np.repeat(np.arange(ref.n_free), np.diff(ref.offf)) > ref.nbf)
    r0 = ref.rebuilds
    for s in (ref, early):
        s.run(500)
    assert ref.rebuilds - r0 >= 5 and early.rebuilds == ref.rebuilds  # springs carried over
    assert early.flip_seconds > 0
    rows = np.repeat(np.arange(early.n_free), np.diff(early.offf))
    assert np.all(rows < early.nbf)  # still turned around after its rebuilds
    # rounding alone: the two runs part by ~1e-14 per step, growing ~e-fold every ~250 steps
    # on this settling bed (2e-12 after 450 steps; a spring carried with the wrong sign
    # over a rebuild would part them at once)
    for a, b in ((early.v, ref.v), (early.w, ref.w)):
        scale = np.abs(b).max()
        assert scale > 0 and np.abs(a - b).max() < 1e-9 * scale
    assert not np.array_equal(early.v, ref.v)  # another summation order really ran
