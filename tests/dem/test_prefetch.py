"""The software prefetch intrinsics of the force kernel (tpmsflow.dem.prefetch)."""

import re

import numpy as np
from numba import njit

from tpmsflow.dem.prefetch import prefetch, prefetch_w


@njit
def _gather(x, out, idx, ahead):
    """out[idx[k]] += 2 x[idx[k]] row by row; with ``ahead`` > 0 the rows ``ahead`` entries on
    are prefetched first (near the end, the last entry's), as the force kernel does."""
    s = 0.0
    n = idx.shape[0]
    for k in range(n):
        if ahead > 0:
            jj = np.uint64(idx[min(k + ahead, n - 1)])
            prefetch(x, jj)
            prefetch_w(out, jj)
        j = idx[k]
        for a in range(x.shape[1]):
            out[j, a] += 2.0 * x[j, a]
            s += x[j, a]
    return s


def test_prefetch_changes_no_value_and_emits_the_instruction():
    """A prefetch is a hint: the kernel's results are bitwise those without it, up to the
    last row, and right; and the compiled code does contain the instruction (a stub that
    emitted nothing would pass the first checks only)."""
    rng = np.random.default_rng(3)
    x = rng.standard_normal((5000, 3))
    idx = rng.integers(0, x.shape[0], 20000).astype(np.int32)
    idx[-1] = x.shape[0] - 1
    results = []
    for ahead in (0, 8):
        out = np.zeros_like(x)
        results.append((_gather(x, out, idx, ahead), out))
    assert results[0][0] == results[1][0]
    assert np.array_equal(results[0][1], results[1][1])
    want = np.bincount(idx, minlength=x.shape[0])[:, None] * 2 * x  # (repeated sums: rounding)
    np.testing.assert_allclose(results[0][1], want, rtol=1e-13, atol=0)
    asm = "\n".join(_gather.inspect_asm().values())
    assert re.search(r"\bprefetch\w*|\bprfm\b", asm), "no prefetch instruction in the kernel"
