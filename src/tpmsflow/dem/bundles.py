"""The grouped arguments of the engine's two driver kernels (:func:`~tpmsflow.dem.forces.
compute_forces`, :func:`~tpmsflow.dem.integrate.advance`): named tuples of arrays, one per
concept, that Numba passes by value into compiled code.

The drivers unpack them and call the parallel kernels (``forces._unit_forces``,
``integrate.initial_integrate``, ...) with plain arrays, as before: a ``prange`` kernel whose
arrays arrive one by one is compiled with them marked non-aliasing, which it might not be if
they arrived inside a tuple. So the grouping changes who reads the fields, not the machine
code of the loops (a run is bitwise the same as with the positional signatures it replaced).
Measured against them (dense settled 50k bed, k_c = 0, ``benchmarks/bench_engine.py``, the two
versions in alternating processes, 3 rounds of 3 x 500 steps, medians): 1 thread 7.05e6
positional / 7.12e6 grouped particle-steps/s; 2 threads (2 rounds) 1.20-1.52e7 / 1.08-1.20e7,
within this VM's run-to-run noise.

``Simulation`` (:mod:`tpmsflow.dem.run`) builds them before each call from its attributes,
which a neighbour rebuild replaces (cell order, new lists): a bundle is a view of the state of
one call, never stored.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Free(NamedTuple):
    """The free particles (rows 0..n-1, in cell order since the last rebuild)."""

    x: np.ndarray     #: (n, 3) position [m]
    v: np.ndarray     #: (n, 3) velocity [m s-1]
    w: np.ndarray     #: (n, 3) angular velocity [rad s-1]
    f: np.ndarray     #: (n, 3) force sum [N]
    t: np.ndarray     #: (n, 3) torque sum [N m]
    ovl: np.ndarray   #: (n,) largest δ/(r_i + r_j) over i's contacts [1] (tracked steps only)
    rad: np.ndarray   #: (n,) radius [m]
    mass: np.ndarray  #: (n,) mass [kg]
    hm: np.ndarray    #: (n,) kick factor dt/2m [s kg-1] (0: asleep)
    hr: np.ndarray    #: (n,) kick factor dt/2I [s kg-1 m-2] (0: asleep)
    x0: np.ndarray    #: (n, 3) position at the last rebuild [m]


class Frozen(NamedTuple):
    """The frozen (wall) particles: never integrated, binned once."""

    x: np.ndarray    #: (m, 3) position [m]
    rad: np.ndarray  #: (m,) radius [m]


class Entries(NamedTuple):
    """One neighbour list (free-free half list, or free-frozen) with its contact state and the
    contact law's coefficients of its pairs (``contact.pair_coefficients``)."""

    off: np.ndarray    #: (n + 1,) row offsets: entries of free particle i are off[i]:off[i+1]
    nb: np.ndarray     #: (entries,) partner index
    row: np.ndarray    #: (entries,) free particle of each entry (``lists.entry_rows``)
    hist: np.ndarray   #: (entries, 3) tangential spring [m]
    touch: np.ndarray  #: (entries,) contact flag of the last evaluation (``history.touch_flags``)
    rec: np.ndarray    #: (entries, 3) recorded (δ [m], F_n [N], |F| [N]), or (0, 3) when not recorded
    coef: np.ndarray   #: the contact law's coefficients of these pairs


class Box(NamedTuple):
    """The open box [lo, hi] and the free particles' exit records."""

    lo: np.ndarray         #: (3,) lower corner [m]
    hi: np.ndarray         #: (3,) upper corner [m]
    exit_step: np.ndarray  #: (n,) step at which the centre left the box (``NO_EXIT``: inside)
    exit_face: np.ndarray  #: (n,) face left through (0..5, ``params.FACES``), -1 inside


class Work(NamedTuple):
    """How the force work is dealt to the threads, and the kernels' scratch."""

    units: np.ndarray      #: (units + 1,) row bounds of the force units (``partition.force_units``)
    uwork: np.ndarray      #: (units,) work of each unit (``partition.unit_work``)
    scr: np.ndarray        #: (slots, N_SCRATCH * BATCH) float scratch, one slot per thread
    sci: np.ndarray        #: (slots, N_SCRATCH_INT, BATCH) int64 scratch
    chunk_max: np.ndarray  #: (N_CHUNKS, 2) per-chunk maxima of the drift (rebuild and step guards)
