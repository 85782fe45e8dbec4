"""tpmsflow: DEM discharge of metal powder from TPMS unit cells.

The package never imports Snakemake; ``workflow/scripts`` are thin adapters over it.
"""

import os as _os

__version__ = "0.1.0"

# Numba's TBB layer (picked first when libtbb is present) was seen to hang at interpreter exit
# in unload_tbb here; OpenMP, then workqueue, unless the user chose a layer explicitly.
# Cost of one parallel region launched from compiled code (empty prange, development VM,
# 2026-12-16): OpenMP 0.8 us on 1 thread / 2 us on 2, TBB 1.3-2 / 6-57 us (growing over the
# run; a loop of 140 000 regions on 2 threads did not finish in 11 min), workqueue ~100 us on
# either (``dem.run`` warns when it ends up on workqueue or TBB).
if "NUMBA_THREADING_LAYER" not in _os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in _os.environ:
    import numba as _numba

    _numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
