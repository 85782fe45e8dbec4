"""``benchmarks/step_cost.py --springs`` times the force kernel with the springs held in other
layouts than the engine's; the timings only mean something if every layout computes the same
contacts. Checked here on a small cohesive bed in contact: float64 layouts give the engine's
forces, torques and springs bitwise, float32 ones agree to float32 rounding of the springs."""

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
