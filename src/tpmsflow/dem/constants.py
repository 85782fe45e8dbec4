"""Dtypes, particle kinds and flags of the DEM engine, in one place (numba_celltree style)."""

import numpy as np

from ..params import FACES  # noqa: F401  (re-exported: the exit-face codes index it)

#: floating dtype of every state array (no float32 anywhere in the integrator)
FLOAT = np.float64
#: dtype of particle ids and CSR offsets
INDEX = np.int64
#: dtype of neighbour indices inside the CSR lists
NBR = np.int32

#: particle kinds
FREE = 0
FROZEN = 1
KIND_NAMES = {FREE: "free", FROZEN: "frozen"}

NO_EXIT = -1

#: number of fixed chunks for the drift kernel's max reductions; fixed (not the thread count)
#: so that the reduction does not depend on how many threads run it
N_CHUNKS = 64

#: most units of the half-list force kernel (``partition.force_units``: whole z-layers, one
#: each when the grid has fewer, or equal-work units cut at any particle where those balance
#: the threads better); fixed, not the thread count, so that the summation order does not
#: depend on it. The figures below are those of the layer units (2026-12-16).
#: Even units run in parallel, then odd ones, each phase's units dealt to the threads in
#: groups of about equal work (forces._unit_forces). Measured on the 10k falling lattice
#: (35 layers, 1-3 per unit at 16), force kernel alone, 1 / 2 threads, 12 alternating rounds:
#: 16 units 1.71-1.72x, 32 units 1.77-1.79x, 64 (one layer each) 1.77-1.80x
N_UNITS = 64

#: status codes returned by the numba time loop
STATUS_DONE = 0
STATUS_REBUILD = 1
STATUS_STEP_GUARD = 2

#: list entries per batch of the force kernel: the entries are tested, the contacts among them
#: gathered into a scratch block, their contact law evaluated as SIMD code, and the results
#: added to the particles (see forces._list_forces). Measured on the flowing L = 40 d cell
#: (force kernel alone, 1 thread, Intel Xeon VM, the kernel of 2026-12-15): 32 -> 63.4,
#: 64 -> 60.4, 128 -> 63.4, 256 -> 68.8 ns per particle. Measured again on the kernel with the
#: partner prefetch (2026-12-20, AMD EPYC Zen 5 VM, L1d 48 KB; copies of the kernel with each
#: BATCH in one process, 11-15 alternating rounds, each against the copy with 64, medians of
#: the paired ratios): settled 10k bed 0.962-0.993 (128), 0.942-0.956 (192); settled 10^6 bed
#: 0.951-0.977 (128), 0.933-0.951 (192); the L = 40 d cell flowing at t* = 0.5 0.934 (128),
#: 0.925 (192); the falling 10k lattice 0.994 (128), 0.987 (192); 96 in between, 256 worse
#: than 64 at 10k (1.048). 128: its scratch (33 + 4 rows of 8 B per contact, 38 KB when every
#: entry of a batch is a contact) stays inside a 48 KB L1d, where 192's (57 KB) would not.
#: The sums are the same bitwise for any BATCH (entries are added in entry order).
#: Compiled into the kernels: after an edit here run `python -m tpmsflow.kernel_sources
#: --write` (tpmsflow.dem._sources; compute_forces also refuses scratch of another size than
#: the compiled one rather than write past it)
BATCH = 128

#: the force kernel prefetches the state (x, v, w) and the sums (f, t) of the partner this many
#: free-free list entries ahead (forces._list_forces; 0: none). Measured (force kernel
#: alone on ranges of one settled SJKR bed, benchmarks/step_cost.py --ranges machinery, 1
#: thread, AMD EPYC VM, 7 rounds, medians): 10^6 bed 143.6 -> 131.4 ns per particle (distance
#: 4: 128.4, 16: 129.1, 32: 127.7); x alone prefetched: 144.6 (no gain); 2 x 10^5 bed
#: 136.4 -> 123.1; 10^4 rows 108.5 -> 112.6 (the extra instructions where the data is cached).
#: Whole steps (step_cost.py --interleave, alternating with the engine before): 10^6 bed
#: 158.6 -> 142.6 ns per particle-step, 2 x 10^5 155.1 -> 134.3, 10^4 unchanged (116 ns);
#: 10^6 / 10^4 1.36-1.46x -> 1.23-1.29x, 2 x 10^5 / 10^4 1.33x -> 1.16-1.17x.
#: Compiled into the kernels: after an edit here run `python -m tpmsflow.kernel_sources --write`
PREFETCH_AHEAD = 8
