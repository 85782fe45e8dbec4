"""Observables computed from the engine's arrays without copying the whole state."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._sources import cache_ok
from .constants import NO_EXIT

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "e700f7d98e1ca74f"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


@njit(cache=CACHE)
def kinetic_energy(n, v, w, rad, mass):
    """Translational + rotational kinetic energy [J] of the first n particles (serial sum: the
    result does not depend on the thread count)."""
    e = 0.0
    for i in range(n):
        vv = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        ww = w[i, 0] * w[i, 0] + w[i, 1] * w[i, 1] + w[i, 2] * w[i, 2]
        e += 0.5 * mass[i] * vv + 0.2 * mass[i] * rad[i] * rad[i] * ww
    return e


@njit(cache=CACHE)
def count_inside(n, exit_step):
    c = 0
    for i in range(n):
        if exit_step[i] == NO_EXIT:
            c += 1
    return c


@njit(cache=CACHE)
def hertz_potential(n, x, rad, xw, radw, offf, nbf, offw, nbw, ystar_ff, ystar_fw):
    """Elastic energy [J] stored in all Hertz contacts: sum of (8/15) E* sqrt(R*) delta^2.5 over
    the free-free half list (each pair once) and the free-frozen list."""
    e = 0.0
    for i in range(n):
        for k in range(offf[i], offf[i + 1]):
            j = nbf[k]  # half list: each pair once
            r = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
            d = rad[i] + rad[j] - r
            if d > 0:
                rs = rad[i] * rad[j] / (rad[i] + rad[j])
                e += (8.0 / 15.0) * ystar_ff * math.sqrt(rs) * d ** 2.5
        for k in range(offw[i], offw[i + 1]):
            j = nbw[k]
            r = math.sqrt((x[i, 0] - xw[j, 0]) ** 2 + (x[i, 1] - xw[j, 1]) ** 2 + (x[i, 2] - xw[j, 2]) ** 2)
            d = rad[i] + radw[j] - r
            if d > 0:
                rs = rad[i] * radw[j] / (rad[i] + radw[j])
                e += (8.0 / 15.0) * ystar_fw * math.sqrt(rs) * d ** 2.5
    return e


def contact_table(n, pid, pidw, offf, nbf, offw, nbw, recf, recw):
    """Each contact once (free-free pairs from the half list as i_id < j_id, and all free-frozen
    pairs, i_id the free particle).

    Returns dict of arrays: i_id, j_id, overlap [m], normal_force [N] (signed, + = repulsive,
    cohesion included), total_force [N] (|F_n + F_t|), j_frozen (bool).
    """
    owner_f = np.repeat(np.arange(n), np.diff(offf[: n + 1]))
    owner_w = np.repeat(np.arange(n), np.diff(offw[: n + 1]))
    jf = nbf.astype(np.int64)
    sel_f = recf[:, 0] > 0
    pa, pb = pid[owner_f[sel_f]], pid[jf[sel_f]]
    sel_w = recw[:, 0] > 0
    return {
        "i_id": np.concatenate([np.minimum(pa, pb), pid[owner_w[sel_w]]]),
        "j_id": np.concatenate([np.maximum(pa, pb), pidw[nbw[sel_w]]]),
        "overlap": np.concatenate([recf[sel_f, 0], recw[sel_w, 0]]),
        "normal_force": np.concatenate([recf[sel_f, 1], recw[sel_w, 1]]),
        "total_force": np.concatenate([recf[sel_f, 2], recw[sel_w, 2]]),
        "j_frozen": np.concatenate([np.zeros(sel_f.sum(), bool), np.ones(sel_w.sum(), bool)]),
    }
