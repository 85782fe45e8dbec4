"""Issue 6's hard cases at the packing and discharge steps: heavily overlapping particles are
relaxed by the packing step and refused, with a message, by the discharge step."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tpmsflow.dem import StabilityError
from tpmsflow.dem.scenes import synthetic_cell
from tpmsflow.discharge import run_discharge
from tpmsflow.packing import make_packing, n_particles
from tpmsflow.params import D_PARTICLE

D = D_PARTICLE  # [m]


def _max_overlap_over_d(pos, box):
    tree = cKDTree(np.mod(pos, box), boxsize=box)
    pairs = tree.query_pairs(D, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    dx = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    dx -= box * np.round(dx / box)
    return float(np.max(1.0 - np.linalg.norm(dx, axis=1) / D))


def test_packing_relaxes_a_start_with_overlaps_above_30_percent():
    """The packing step starts from uniform random centres (make_packing's own start, same seed),
    where pairs overlap by far more than 30 % of d, and relaxes them below its tolerance."""
    L, seed = 12 * D, 5
    n = n_particles(L, D)
    start = np.random.default_rng(seed).random((n, 3)) * L  # make_packing's initial state
    assert _max_overlap_over_d(start, L) > 0.3
    pack = make_packing(L, d=D, seed=seed)
    pos = np.asarray(pack["position"].values) + 0.5 * L
    assert _max_overlap_over_d(pos, L) < 2e-3


def test_discharge_refuses_a_cell_with_a_30_percent_overlap(settings_for):
    s = settings_for()
    pos = [[0.0, 0.0, 0.0], [0.7 * D, 0.0, 0.0], [0.0, 0.0, 3 * D]]
    cell = synthetic_cell(pos, [0, 0, 1], s.L)
    with pytest.raises(StabilityError, match=r"overlap / d = 0\.3 exceeds the limit 0\.15"):
        run_discharge(cell, s, 0.0, log=lambda m: None)
