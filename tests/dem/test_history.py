"""Contact history (:mod:`tpmsflow.dem.history`): the per-entry contact flags and tangential
springs follow the contacts, between rebuilds too."""

import numpy as np

from tpmsflow.dem import Material, Simulation
from tpmsflow.dem.scenes import dense_pack


def test_contact_flags_follow_the_contacts():
    """The force kernel's per-entry contact flags (only the springs of flagged entries are ever
    zeroed): after a force evaluation, between rebuilds too, an entry is flagged exactly when
    it was in contact (its record), and every unflagged entry has a spring of exactly +0.0, the
    invariant ``touch_flags`` derives at rebuilds and loads; checked on a dense cohesive bed
    settling, where contacts close and open (some ended within one step, without a rebuild)."""
    from tpmsflow.dem.history import touch_flags
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    ended = 0
    for _ in range(8):
        rebuilds, was = sim.rebuilds, sim.touchf.copy()
        sim.run(23)
        if sim.rebuilds == rebuilds:
            ended += int(np.sum((was == 1) & (sim.touchf == 0)))
        for touch, hist, rec in ((sim.touchf, sim.histf, sim._recf),
                                 (sim.touchw, sim.histw, sim._recw)):
            assert np.array_equal(touch, (rec[:, 0] > 0).astype(np.uint8))
            assert not np.any(hist[touch == 0].view(np.int64))  # +0.0 exactly
            assert np.all(touch_flags(hist) <= touch)
    assert ended > 0
