"""The measurement switches add work but never change the physics."""

import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.dem.scenes import frozen_shell_slab
from tpmsflow.params import D_PARTICLE

D = D_PARTICLE  # [m]
R = D / 2


@pytest.mark.parametrize("switch", ["integrate_frozen", "frozen_pairs"])
def test_measurement_switches_leave_results_bitwise_unchanged(switch, big):
    wall = frozen_shell_slab()
    rng = np.random.default_rng(1)
    free = np.stack([rng.uniform(-2, 2, 20) * D, rng.uniform(-2, 2, 20) * D,
                     R + 0.5 * D + np.arange(20) * 1.1 * D], 1)
    pos = np.concatenate([free, wall])
    kind = np.r_[np.full(20, FREE), np.full(len(wall), FROZEN)]
    out = []
    for on in (False, True):
        st = make_state(pos, R, kind=kind)
        sim = Simulation(st, *big, Material(cohesion=35e3), dt=1e-6, **{switch: on})
        sim.run(3000, every=700, callback=lambda s: None)
        out.append((sim.x.copy(), sim.v.copy(), sim.histw.copy(), sim.contacts()["overlap"]))
    assert len(out[0][3]) > 0
    for a, b in zip(*out):
        assert np.array_equal(a, b)
