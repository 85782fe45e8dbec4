"""tpmsflow: DEM discharge of metal powder from TPMS unit cells.

The package never imports Snakemake; ``workflow/scripts`` are thin adapters over it.
"""

__version__ = "0.1.0"
