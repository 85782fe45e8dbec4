"""NetCDF output that is never half-written, and the provenance every file carries."""

from __future__ import annotations

import datetime as _dt
import os
import subprocess
from pathlib import Path

import numpy as np

from . import __version__, atomic

#: the study this project reproduces (global ``references`` attribute)
REFERENCES = (
    "Gupta, Ness & Haeri, 'Effect of cohesion on the gravity-driven evacuation of metal powder "
    "through Triply-Periodic Minimal Surface structures' (DEM study, LIGGGHTS)"
)


def git_revision() -> str:
    """Short git revision of the source tree, with ``-dirty`` if modified; ``unknown`` outside git."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=here, capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()
        return rev or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def cpu_model() -> str:
    """The processor's model name and the cores this process may use (Linux), e.g.
    ``AMD EPYC (2 cores)``; ``unknown`` where /proc/cpuinfo cannot be read."""
    name = "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 0
    return f"{name} ({cores} cores)"


def provenance_attrs(title: str, **extra) -> dict:
    """Global CF attributes: Conventions, title, source (version + git revision), history, references."""
    import numba

    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {
        "Conventions": "CF-1.10",
        "title": title,
        "source": f"tpmsflow {__version__} (git {git_revision()}); numba {numba.__version__}; numpy {np.__version__}",
        "history": f"{now} created by tpmsflow {__version__}",
        "references": REFERENCES,
    }
    attrs.update(extra)
    return attrs


#: encoding keys of a variable kept when its file is written (with Fletcher-32 added)
_KEPT_ENCODING = ("dtype", "_FillValue", "zlib", "complevel", "shuffle", "compression", "endian",
                  "units", "calendar", "scale_factor", "add_offset")


#: deflate level of a compressed product (``write_netcdf(..., compress=True)``): zlib 4 with the
#: byte shuffle. Measured on the Schwarz-P k_c = 35 run at L = 100 d: 796 -> 482 kB; on the
#: six-run kinematics.nc (mostly NaN-padded slabs): 5.4 -> 1.3 MB; the values are unchanged
COMPLEVEL = 4


def write_netcdf(ds, path: str | os.PathLike, compress: bool = False) -> Path:
    """Write an xarray Dataset to ``path`` atomically (:mod:`tpmsflow.atomic`): a temporary file in
    the same folder with the umask's permissions, flushed to disk, then renamed.

    ``compress``: deflate every numeric array (lossless zlib, :data:`COMPLEVEL`, with shuffle):
    for the products that are committed and shared (run files, the aggregates), not for the
    large intermediates that are rewritten often (packings, cells).

    A reader (or Snakemake) never sees a partially written file under ``path``; on any error the
    temporary file is removed, a previous ``path`` is left as it was, and the exception propagates
    (a failed write, e.g. a full disk, as :class:`tpmsflow.atomic.WriteError` naming ``path``).
    """
    path = Path(path)
    # Fletcher-32 checksums on every numeric array: a file damaged on disk fails to read
    # (tpmsflow.integrity) instead of giving wrong numbers
    encoding = {}
    for name, var in ds.variables.items():
        if var.ndim >= 1 and var.size > 0 and var.dtype.kind in "biuf":
            # the variable's own encoding (explicit encoding replaces it), less what only describes
            # where it was read from (source, chunking, its file's "coordinates")
            enc = {k: v for k, v in var.encoding.items() if k in _KEPT_ENCODING}
            encoding[name] = dict(enc, fletcher32=True)
            if compress:
                encoding[name].update(zlib=True, complevel=COMPLEVEL, shuffle=True)
    with atomic.writing(path) as tmp:
        try:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
        except RuntimeError as exc:  # the netCDF library's errors ("NetCDF: HDF error", ...)
            raise atomic.WriteError(path, exc) from exc
    return path
