"""The benchmark scenes' tiled beds (``benchmarks/scenes.random_pack_in_box(tiles=K)``): K x K
copies of a periodic packing side by side must meet without overlaps beyond the packing's own,
inside walls that no free sphere touches."""

import argparse
import pathlib
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from scenes import bed_argument, random_pack_in_box, two_counts  # noqa: E402

from tpmsflow.dem import FREE, FROZEN  # noqa: E402


def _max_overlap(x, d):
    """Largest overlap (d - distance) / d of the spheres of diameter d centred at x (0: none)."""
    pairs = cKDTree(x).query_pairs(d, output_type="ndarray")
    dist = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    return float(max(0.0, ((d - dist) / d).max(initial=0.0)))


def test_tiled_bed_meets_without_overlaps(tmp_path):
    one, lo1, hi1 = random_pack_in_box(2000, cache=tmp_path)
    same, lo, hi = random_pack_in_box(2000, cache=tmp_path, tiles=1)
    assert np.array_equal(one.x, same.x) and np.array_equal(lo1, lo) and np.array_equal(hi1, hi)
    four, lo4, hi4 = random_pack_in_box(2000, cache=tmp_path, tiles=2)
    d = 2 * one.radius[0]
    free1, free4 = one.x[one.kind == FREE], four.x[four.kind == FREE]
    assert len(free4) == 4 * len(free1)
    # the depth is the cube's, the footprint twice as wide
    assert lo4[2] == lo1[2] and hi4[2] == hi1[2]
    assert np.allclose(hi4[:2] - lo4[:2], 2 * (hi1[:2] - lo1[:2]) - 6 * d)
    # across the seams as inside one cube: overlaps only at the packing's tolerance (2e-3 d)
    assert _max_overlap(free1, d) < 2.5e-3
    assert _max_overlap(free4, d) < 2.5e-3
    # the seams are closed: a free sphere next to a seam has its neighbours across it
    nb1 = np.array([len(p) - 1 for p in cKDTree(free1).query_ball_point(free1, r=1.1 * d)])
    nb4 = np.array([len(p) - 1 for p in cKDTree(free4).query_ball_point(free4, r=1.1 * d)])
    assert nb4.mean() > nb1.mean()  # fewer spheres lie at an outer face of the wider bed
    # no free sphere touches the walls
    walls = four.x[four.kind == FROZEN]
    assert cKDTree(walls).query(free4)[0].min() >= d * (1 - 1e-9)


def test_tiles_below_one_are_refused(tmp_path):
    with pytest.raises(ValueError, match="tiles = 0"):
        random_pack_in_box(2000, cache=tmp_path, tiles=0)


def test_bed_and_pair_arguments():
    """The scripts' ``N[xK]`` beds (step_cost.py, thread_scaling.py) and ``A,B`` pairs: counts
    >= 1, anything else refused with the text named."""
    assert bed_argument("10000") == (10000, 1)
    assert bed_argument("10000x10") == (10000, 10)
    assert two_counts("1024,4", ",", "BC,SL", "counts") == (1024, 4)
    for bad, word in (("10000x0", "must be >= 1"), ("0", "must be >= 1"),
                      ("10kx2", "expected"), ("10x2x3", "expected")):
        with pytest.raises(argparse.ArgumentTypeError, match=f"'{bad}'.*{word}"):
            bed_argument(bad)
    with pytest.raises(argparse.ArgumentTypeError, match="expected"):
        two_counts("1024", ",", "BC,SL", "counts")  # no default second count: both needed
