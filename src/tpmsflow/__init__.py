"""tpmsflow: DEM discharge of metal powder from TPMS unit cells.

The package never imports Snakemake; ``workflow/scripts`` are thin adapters over it.
"""

import os as _os

__version__ = "0.1.0"

# Numba's TBB layer (picked first when libtbb is present) was seen to hang at interpreter exit
# in unload_tbb here; OpenMP, then workqueue, unless the user chose a layer explicitly.
if "NUMBA_THREADING_LAYER" not in _os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in _os.environ:
    import numba as _numba

    _numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
