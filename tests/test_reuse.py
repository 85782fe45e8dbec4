"""``benchmarks/reuse.py`` counts the force kernel's cache misses with an LRU model instead of
timing it. Checked here: its stack-distance count against a plain LRU cache simulated line by
line, and its access sequence on a small bed in contact against what the lists hold."""

import pathlib
import sys
from collections import OrderedDict

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import reuse  # noqa: E402
from scenes import settling_pack  # noqa: E402

from tpmsflow.dem import Material, Simulation  # noqa: E402


def _lru_by_hand(lines, cap):
    """Whether each access misses an LRU cache of ``cap`` lines, simulated access by access."""
    cache = OrderedDict()
    missed = np.zeros(lines.size, bool)
    for t, line in enumerate(lines):
        if line in cache:
            cache.move_to_end(line)
        else:
            missed[t] = True
            cache[line] = True
            if len(cache) > cap:
                cache.popitem(last=False)
    return missed


def test_stack_distances_count_the_misses_of_an_lru_cache():
    rng = np.random.default_rng(7)
    # a mix of streams and re-reads at every distance, as the kernel makes
    lines = np.concatenate([rng.integers(0, 40, 3000), np.arange(500) % 97,
                            rng.integers(0, 400, 3000)]).astype(np.int64)
    kinds = (lines % 3).astype(np.int8)
    caps = np.array([1, 2, 5, 16, 40, 97, 200, 1000], np.int64)
    t0 = 3000
    miss, cold = reuse.lru_misses(lines, kinds, caps, 400, 3)
    # counted from t0 on: the accesses before only fill the cache
    warm, _ = reuse.lru_misses(lines, kinds, caps, 400, 3, t0)
    for c, cap in enumerate(caps):
        missed = _lru_by_hand(lines, cap)
        assert miss[c].sum() == np.count_nonzero(missed), cap
        for k in range(3):  # each kind's misses, too
            assert miss[c, k] == np.count_nonzero(missed[kinds == k]), (cap, k)
        assert warm[c].sum() == np.count_nonzero(missed[t0:]) < miss[c].sum(), cap
    assert cold.sum() == np.unique(lines).size == miss[-1].sum()  # 1000 lines hold them all


@pytest.fixture(scope="module")
def bed():
    st, lo, hi = settling_pack(600, seed=3)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6, n_threads=1)
    sim.run(6000)  # fallen onto the floor: in contact
    return sim


def test_the_access_sequence_touches_what_the_lists_hold(bed):
    sim = bed
    lines, kinds, nlines = reuse.kernel_accesses(sim)
    assert lines.size > 0 and lines.max() < nlines and np.all(lines[1:] != lines[:-1])
    sizes = reuse.array_rows(sim)
    assert sizes["x"] == sim.n_free and sizes["histf"] == sim.nbf.size
    assert sizes["radw"] == sim.xw.shape[0] and sizes["touchw"] == sim.nbw.size
    assert set(sizes) == {name for name, _ in reuse.ARRAYS}
    base, total = reuse.line_bases(sizes)
    assert total == nlines
    width = dict(reuse.ARRAYS)

    def lines_of(name, rows):
        rows = np.asarray(rows, np.int64)
        a = base[name] + rows * width[name] // reuse.LINE
        b = base[name] + (rows * width[name] + width[name] - 1) // reuse.LINE
        return set(a.tolist()) | set(b.tolist())

    touched = set(np.unique(lines).tolist())
    contact = sim.nbf[sim.touchf.astype(bool)]
    assert contact.size > sim.n_free  # a bed in contact
    # every entry's partner x, every contact's spring and partner f; every list entry
    assert lines_of("x", sim.nbf) <= touched
    assert lines_of("f", contact) <= touched
    assert lines_of("histf", np.flatnonzero(sim.touchf)) <= touched
    assert lines_of("nbf", np.arange(sim.nbf.size)) <= touched
    assert lines_of("xw", sim.nbw) <= touched
    # a spring not in contact is never touched (unless it shares a line with one that is)
    open_only = lines_of("histf", np.flatnonzero(sim.touchf == 0)) - lines_of(
        "histf", np.flatnonzero(sim.touchf))
    assert open_only and not (open_only & touched)
    assert kinds.min() >= 0 and kinds.max() < len(reuse.KINDS)
    # with a cache that holds everything only the first touches miss
    caps = np.array([nlines + 1], np.int64)
    miss, cold = reuse.lru_misses(lines, kinds, caps, nlines, len(reuse.KINDS))
    assert miss.sum() == cold.sum() == len(touched)
