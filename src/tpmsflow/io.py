"""NetCDF output that is never half-written, and the provenance every file carries."""

from __future__ import annotations

import datetime as _dt
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from . import __version__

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


def write_netcdf(ds, path: str | os.PathLike) -> Path:
    """Write an xarray Dataset to ``path`` atomically: a temporary file in the same folder, then rename.

    A reader (or Snakemake) never sees a partially written file under ``path``; on any error the
    temporary file is removed and the exception propagates.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="netcdf4")
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path
