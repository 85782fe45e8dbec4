"""Benchmark scenes shared by bench_engine.py and compare_peers.py."""

from __future__ import annotations

import numpy as np

from tpmsflow.dem import FREE, FROZEN, make_state
from tpmsflow.params import D_PARTICLE


def fcc_block(nx, ny, nz, spacing, jitter, seed=0, d=D_PARTICLE):
    """FCC lattice of nearest-neighbour distance ``spacing`` x d [1], jittered by <= jitter x d.

    Returns positions [m] with the lowest sphere bottoms at z = 0 and x, y >= 0.
    """
    rng = np.random.default_rng(seed)
    a = spacing * d * np.sqrt(2.0)  # cubic cell edge
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    ii, jj, kk = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    cells = np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)
    pos = (cells[:, None, :] + base[None, :, :]).reshape(-1, 3) * a
    pos += rng.uniform(-jitter, jitter, pos.shape) * d
    pos -= pos.min(axis=0)
    pos += d / 2
    return pos


def floor_of_frozen(xmax, ymax, z, d=D_PARTICLE):
    """A square layer of frozen spheres (spacing d) covering [0, xmax] x [0, ymax] at height z."""
    xs = np.arange(-d, xmax + 2 * d, d)
    ys = np.arange(-d, ymax + 2 * d, d)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def settling_pack(n_target, seed=0, d=D_PARTICLE, spacing=1.08, jitter=0.03):
    """~n_target free spheres in an FCC block (solid fraction ~0.59) above a frozen floor.

    Returns (state, box_lo, box_hi): the box leaves room on every side so nothing leaves it.
    """
    # block with roughly square footprint, height ~ 1.2 x width
    per = max(1, round((n_target / 4 / 1.2) ** (1 / 3)))
    nx = ny = per
    nz = max(1, round(n_target / (4 * nx * ny)))
    free = fcc_block(nx, ny, nz, spacing, jitter, seed, d)
    free[:, 2] += d  # above the floor centres at z = 0 (floor top at d/2)
    floor = floor_of_frozen(free[:, 0].max(), free[:, 1].max(), 0.0, d)
    pos = np.concatenate([free, floor])
    kind = np.concatenate([np.full(len(free), FREE), np.full(len(floor), FROZEN)])
    state = make_state(pos, d / 2, kind=kind)
    lo = pos.min(axis=0) - 5 * d
    hi = pos.max(axis=0) + 5 * d
    return state, lo, hi
