"""The force driver (:mod:`tpmsflow.dem.forces`): the batched force kernel against an
entry-by-entry evaluation of the contact law."""

import numpy as np

from tpmsflow.dem import Material, Simulation
from tpmsflow.dem.scenes import dense_pack


def _reference_forces(sim):
    """Forces, torques, springs and records of every list entry, evaluated one entry at a time
    in plain Python with the contact law (``pair_force.py_func``), as the row-by-row kernel did
    before the batches."""
    from tpmsflow.dem.contact import P_GN, P_GSTAR, P_GT, P_KC, P_MU, P_YSTAR, pair_force
    law = pair_force.py_func
    n = sim.n_free
    f = sim.mass[:, None] * sim.g[None, :]
    t = np.zeros((n, 3))
    out = {}
    for off, nb, hist, xs, rads, coef, frozen in (
            (sim.offf, sim.nbf, sim.histf, sim.x, sim.radius, sim.pff, False),
            (sim.offw, sim.nbw, sim.histw, sim.xw, sim.radw, sim.pfw, True)):
        h = np.zeros_like(hist)
        rec = np.zeros_like(hist)
        for i in range(n):
            for k in range(off[i], off[i + 1]):
                j = nb[k]
                d = sim.x[i] - xs[j]
                if d @ d >= (sim.radius[i] + rads[j]) ** 2:
                    continue
                mi = sim.mass[i]
                ms = mi if frozen else mi * sim.mass[j] / (mi + sim.mass[j])
                vr = sim.v[i] - (0.0 if frozen else sim.v[j])
                wj = np.zeros(3) if frozen else sim.w[j]
                fx, fy, fz, qx, qy, qz, hx, hy, hz, delta, fn = law(
                    *d, sim.radius[i], rads[j], ms, *vr, *sim.w[i], *wj, *hist[k],
                    coef[P_YSTAR], coef[P_GSTAR], coef[P_GN], coef[P_GT], coef[P_MU],
                    coef[P_KC], sim.dt)
                F, q = np.array([fx, fy, fz]), np.array([qx, qy, qz])
                f[i] += F
                t[i] -= (sim.radius[i] - 0.5 * delta) * q
                if not frozen:
                    f[j] -= F
                    t[j] -= (sim.radius[j] - 0.5 * delta) * q
                h[k] = hx, hy, hz
                rec[k] = delta, fn, np.linalg.norm(F)
        out["w" if frozen else "f"] = (h, rec)
    return f, t, out


def test_batched_force_kernel_equals_entry_by_entry_reference():
    """The force kernel tests list entries in batches, gathers the contacts, evaluates their
    law as SIMD code and scatters the results; on a dense cohesive bed (several full batches
    per unit, sliding and sticking contacts, frozen floor) it must give what evaluating each
    entry on its own gives: forces, torques, springs (zero for open entries) and records."""
    from tpmsflow.dem.constants import BATCH
    from tpmsflow.dem.contact import P_GSTAR, P_MU
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(400)
    # most units' free-free entries fill several batches; some last batch is partial
    per_unit = np.diff(sim.offf[sim.units])
    assert np.sum(per_unit > 2 * BATCH) >= 8 and np.any(per_unit % BATCH)
    sim.histf[:] += 1e-9  # springs also on open entries: they must come back zeroed
    sim._sync_touch()  # (flagged as such, as a rebuild or a load would)
    f_ref, t_ref, ref = _reference_forces(sim)
    sim._forces(record=True)
    for name, got, want in (("f", sim.f, f_ref), ("t", sim.t, t_ref),
                            ("histf", sim.histf, ref["f"][0]), ("histw", sim.histw, ref["w"][0]),
                            ("recf", sim._recf, ref["f"][1]), ("recw", sim._recw, ref["w"][1])):
        scale = np.abs(want).max(axis=0)
        assert np.all(scale > 0), name
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale.max(), err_msg=name)
    # open entries have exactly zero springs; both contact regimes occur
    open_f = sim._recf[:, 0] == 0
    assert open_f.any() and np.all(sim.histf[open_f] == 0)
    # sliding contacts sit on the Coulomb limit kt |h| = mu |F_n,Hertz+damping| (cohesion
    # excluded); sticking ones below it: both must occur for the test to cover the select
    r0 = sim.radius[0]
    assert np.all(sim.radius == r0)
    delta, fn = sim._recf[~open_f, 0], sim._recf[~open_f, 1]
    r = 2 * r0 - delta
    fn_hd = fn + 35e3 * np.pi * (r0**2 - (r / 2) ** 2)
    kt = 8 * sim.pff[P_GSTAR] * np.sqrt(0.5 * r0 * delta)
    kt_h = kt * np.linalg.norm(sim.histf[~open_f], axis=1)
    ratio = kt_h / (sim.pff[P_MU] * np.abs(fn_hd))
    assert np.all(ratio < 1 + 1e-6)
    assert np.sum(ratio > 1 - 1e-6) > 10 and np.sum(ratio < 0.9) > 10
