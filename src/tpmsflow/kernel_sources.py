"""``python -m tpmsflow.kernel_sources [--write]``: the digests of the sources that the DEM
kernel modules compile in, and whether each module records its current one
(:mod:`tpmsflow.dem._sources`); ``--write`` records them. Exit status 1 when one is stale and
not written."""

import sys
import warnings

if __name__ == "__main__":
    with warnings.catch_warnings():  # the stale modules' warnings: this tool reports them
        warnings.simplefilter("ignore", RuntimeWarning)
        from tpmsflow.dem._sources import main
    sys.exit(main())
