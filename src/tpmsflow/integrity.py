"""Damaged intermediate files are found, named, set aside and rebuilt, never half-trusted.

Every NetCDF the workflow writes carries Fletcher-32 checksums on its arrays
(:func:`tpmsflow.io.write_netcdf`), so a file that was truncated (a copy cut short, a quota) or
altered on disk (bit rot, a stray write) fails to open or fails its checksums when read whole.
:func:`problem` says what is wrong with one file (or None): unreadable, a variable missing for its
kind (packing, cell, run), non-finite or non-positive particle data, or a cell edge ``L`` that
disagrees with the ``L<value>`` of its name.

Two places use it:

- the Snakefile, before scheduling (:func:`set_aside_damaged`): every existing NetCDF under
  results/ is checked (one checked before at the same size, time and inode is not read again);
  a damaged one is moved to ``<name>.corrupt`` with a message naming it, so that Snakemake sees it
  missing and re-runs its producer in the same invocation (a dry run too moves it, and shows the
  job that will rebuild it);
- every job that reads an intermediate (:func:`read_input`): a file damaged after the check stops
  the job with :class:`DamagedInputError`, naming the file and what to do.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

#: variables every file of a kind must hold
REQUIRED = {
    "packing": ("position", "radius"),
    "cell": ("position", "radius", "kind"),
    "run": ("retention", "n_inside", "n_evacuated", "time", "t_star"),
}
#: the kind of a file under results/ from the nearest of its folders with one of these names
#: (results/packings/, results/cells/, results/runs/, results/speed_vs_error/runs/<setting>/, and
#: the same under any sub-folder of results/); any other NetCDF there is only checked readable
KIND_OF_FOLDER = {"packings": "packing", "cells": "cell", "runs": "run"}
SUFFIX = ".corrupt"
CACHE = "results/.verified.json"


class DamagedInputError(RuntimeError):
    """An input file is unreadable or inconsistent; the message names it and what to do."""


def _read_all(path: Path) -> dict:
    """Open ``path`` with the netCDF library and read every variable whole (checksums verified)."""
    import netCDF4

    with netCDF4.Dataset(path, "r") as nc:
        data = {}
        for name, var in nc.variables.items():
            var.set_auto_mask(False)
            data[name] = var[...]
        attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
    return {"vars": data, "attrs": attrs}


def problem(path, kind: str | None = None, d: float | None = None) -> str | None:
    """What is wrong with the NetCDF file ``path`` of ``kind`` (None: nothing found).

    ``d`` [m], the particle diameter: with it, a packing's or cell's ``L`` attribute must equal
    the ``L<L/d>`` of its file name.
    """
    path = Path(path)
    try:
        content = _read_all(path)
    except Exception as exc:  # OSError, RuntimeError ("NetCDF: HDF error"), ...: unreadable
        return f"cannot be read ({type(exc).__name__}: {exc})"
    data, attrs = content["vars"], content["attrs"]
    missing = [v for v in REQUIRED.get(kind, ()) if v not in data]
    if missing:
        return f"lacks the variable(s) {', '.join(missing)} of a {kind} file"
    if kind in ("packing", "cell"):
        pos, rad = np.asarray(data["position"], float), np.asarray(data["radius"], float)
        if pos.size == 0:
            return "holds no particles"
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rad))):
            bad = int(np.count_nonzero(~np.isfinite(pos).all(axis=-1)) + np.count_nonzero(~np.isfinite(rad)))
            return f"has non-finite (NaN or inf) positions or radii ({bad} entries)"
        if np.any(rad <= 0):
            return "has radii <= 0"
        m = re.search(r"_?L([0-9.]+?)_", path.name + "_")
        if d is not None and m and "L" in attrs:
            expected = float(m.group(1)) * float(d)
            if not math.isclose(float(attrs["L"]), expected, rel_tol=1e-6):
                return (f"is a cube of edge L = {float(attrs['L']):.6g} m, but its name says "
                        f"L/d = {m.group(1)}, L = {expected:.6g} m (a file of another L copied here?)")
    return None


def advice(path) -> str:
    return (f"run snakemake again: it moves a damaged intermediate to {Path(path).name}{SUFFIX} "
            f"and re-runs the job that makes it (or delete {path} yourself)")


def read_input(path, kind: str | None = None, d: float | None = None):
    """``path`` checked (:func:`problem`) and loaded whole as an xarray Dataset (file closed);
    :class:`DamagedInputError` naming the file and what to do if it is damaged."""
    import xarray as xr

    reason = problem(path, kind, d)
    if reason is not None:
        raise DamagedInputError(f"input {path} {reason}; {advice(path)}")
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def _stamp(path: Path):
    st = path.stat()
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def kind_of(relative: Path) -> str | None:
    """``packing``, ``cell``, ``run`` or None for a file at ``relative`` (to results/)."""
    for part in reversed(relative.parts[:-1]):
        if part in KIND_OF_FOLDER:
            return KIND_OF_FOLDER[part]
    return None


def set_aside_damaged(workdir=".", d: float | None = None, dryrun: bool = False, log=print) -> list[Path]:
    """Check every existing NetCDF file under ``workdir``/results (its kind from its folder,
    :func:`kind_of`); move each damaged one to ``<name>.corrupt`` (replacing an older one there)
    unless ``dryrun``. Returns the damaged files. Files that passed before with the same size,
    mtime and inode (:data:`CACHE`) are not read again."""
    from . import atomic

    workdir = Path(workdir)
    cache_path = workdir / CACHE
    try:
        cache = json.loads(cache_path.read_text())
    except (OSError, ValueError):
        cache = {}
    verified, damaged = {}, []
    results = workdir / "results"
    for path in sorted(results.rglob("*.nc")) if results.is_dir() else []:
        if path.name.startswith("."):
            continue  # a temporary file of a write in progress
        key = str(path.relative_to(workdir))
        try:
            stamp = _stamp(path)
        except FileNotFoundError:
            continue
        if cache.get(key) == stamp:
            verified[key] = stamp
            continue
        reason = problem(path, kind_of(path.relative_to(results)), d)
        if reason is None:
            verified[key] = stamp
            continue
        damaged.append(path)
        if dryrun:
            log(f"tpmsflow: {path} {reason}; a real run moves it to {path.name}{SUFFIX} and rebuilds it")
        else:
            os.replace(path, path.with_name(path.name + SUFFIX))
            log(f"tpmsflow: {path} {reason}; moved to {path.name}{SUFFIX}, so that its job runs again")
    if verified != cache and cache_path.parent.is_dir():
        try:
            with atomic.writing(cache_path) as tmp:
                tmp.write_text(json.dumps(verified, indent=0, sort_keys=True))
        except OSError:
            pass  # only a cache: the files are checked again next time
    return damaged
