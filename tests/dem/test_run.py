"""The Simulation driver (:mod:`tpmsflow.dem.run`): stability guards, bitwise equality of 1 and 2
threads, the warning on a slow Numba threading layer."""

import numpy as np
import pytest

from tpmsflow.dem import Material, Simulation, StabilityError
from tpmsflow.dem.scenes import dense_pack, gas_in_frozen_box
from tpmsflow.params import D_PARTICLE

D = D_PARTICLE  # [m]


def test_stability_guard_fires_for_large_dt():
    st, lo, hi = dense_pack()
    sim = Simulation(st, lo, hi, Material(), dt=20e-6)
    with pytest.raises(StabilityError) as err:
        sim.run(2000)
    e = err.value
    assert e.limit in (0.15, 0.5 * sim.skin)
    assert e.value > e.limit
    msg = str(e)
    assert f"particle id {e.particle_id}" in msg and "reduce dt" in msg and "step" in msg
    assert np.all(np.isfinite(sim.x))


def test_stability_guard_quiet_at_nominal_dt():
    st, lo, hi = dense_pack()
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(2000)
    assert sim.max_overlap() < 0.05 * D


def test_bitwise_identical_one_and_two_threads():
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    out = []
    for th in (1, 2):
        st, lo, hi = dense_pack(2000)
        sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6, n_threads=th)
        sim.run(1500)
        out.append((sim.pid.copy(), sim.x.copy(), sim.v.copy(), sim.w.copy(), sim.histf.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*out):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("layer", ["workqueue", "tbb"])
def test_warns_on_slow_threading_layer(monkeypatch, layer):
    """A Simulation warns (once) when Numba runs its kernels on the workqueue or TBB layer
    (measured 100 us to ms per parallel region against ~1 us with OpenMP), not on OpenMP."""
    import numba

    import tpmsflow.dem.run as run_mod
    monkeypatch.setattr(run_mod, "_LAYER_WARNED", [])
    monkeypatch.setattr(numba, "threading_layer", lambda: layer)
    st, lo, hi = gas_in_frozen_box(n_side=4, walls=False)
    import warnings
    with pytest.warns(RuntimeWarning, match=f"threading layer is '{layer}'.*libgomp1"):
        Simulation(st, lo, hi, Material(), dt=1e-6)
    with warnings.catch_warnings():  # once per process
        warnings.simplefilter("error")
        Simulation(st, lo, hi, Material(), dt=1e-6)
    monkeypatch.setattr(run_mod, "_LAYER_WARNED", [])
    monkeypatch.setattr(numba, "threading_layer", lambda: "omp")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Simulation(st, lo, hi, Material(), dt=1e-6)
