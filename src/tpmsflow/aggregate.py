"""Aggregate the per-run NetCDF files of a sweep into the two products.

- :func:`aggregate_retention` -> ``results/retention.nc``: ``retention(geometry, k_c, seed, t_star)``
  (with ``time`` [s] along ``t_star``), final retention, t50* and t10* per seed, and their mean and
  spread (sample standard deviation, NaN for a single seed) over the packing seeds.
- :func:`aggregate_kinematics` -> ``results/kinematics.nc``: mid-plane slabs and contact
  histograms at the snapshot times, ``(geometry, k_c, seed, snapshot, ...)``.

Runs of one sweep share L and the time axis; a run with another axis is refused.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import xarray as xr

from . import io, variables

SWEEP = ("geometry", "k_c", "seed")
_RETENTION_VARS = ("retention", "arrested", "n_powder_initial", "wall_time", "particle_steps_per_s", "arrested_t_star")
_KINEMATIC_VARS = (
    "snapshot_time", "snapshot_arrested", "slab_count", "slab_x", "slab_z", "slab_vz", "shell_slab_x",
    "shell_slab_z", "n_contacts", "overlap_hist", "force_hist", "overlap_overflow", "force_overflow",
)


def crossing_time(t: np.ndarray, r: np.ndarray, level: float) -> float:
    """First t at which ``r`` falls to ``level`` or below, linearly interpolated; NaN if never."""
    t, r = np.asarray(t, float), np.asarray(r, float)
    below = np.nonzero(r <= level)[0]
    if below.size == 0:
        return float("nan")
    i = int(below[0])
    if i == 0 or r[i - 1] == r[i]:
        return float(t[i])
    return float(t[i - 1] + (r[i - 1] - level) * (t[i] - t[i - 1]) / (r[i - 1] - r[i]))


def _open(paths: Iterable) -> list[xr.Dataset]:
    from .integrity import read_input

    out = [read_input(p, "run") for p in paths]  # a damaged run file named, with what to do
    if not out:
        raise ValueError("no run files to aggregate")
    return out


def _sweep_point(ds: xr.Dataset, names: Sequence[str]) -> xr.Dataset:
    point = {k: [ds[k].values.item()] for k in SWEEP}
    sub = ds[list(names)]
    sub = sub.drop_vars([c for c in (*SWEEP, "L", "d") if c in sub.coords])
    per_run = [c for c in sub.coords if c not in sub.dims and c not in ("t_star", "time")]
    sub = sub.reset_coords(per_run)  # e.g. snapshot_time differs between runs: a variable, not a coordinate
    return sub.expand_dims(point)


def _order(ds: xr.Dataset, geometries: Sequence[str] | None) -> xr.Dataset:
    if geometries:
        present = [g for g in geometries if g in ds["geometry"].values]
        ds = ds.sel(geometry=present)
    return ds.transpose(*SWEEP, ...)


#: stored in an integer variable of an aggregate where its case was not run (the sweep grid is
#: dense, the runs need not be): CF ``_FillValue``, so xarray reads the case back as NaN
MISSING_INT = -1
_MISSING_NOTE = f"a case not run: NaN (integer variables store {MISSING_INT}, their _FillValue)"


def _missing_as_fill(ds: xr.Dataset) -> xr.Dataset:
    """Give every integer variable (as stored) a ``_FillValue`` of :data:`MISSING_INT`: the outer
    join of the runs turns an integer variable with a case not run into floats with NaN, which
    written back as integers would become INT64_MIN (counts) or 0 (``arrested``: "not
    arrested") without a word."""
    for var in ds.variables.values():
        dtype = np.dtype(var.encoding.get("dtype", var.dtype))
        if dtype.kind in "iu" and var.ndim > 0:
            var.encoding["dtype"] = dtype
            var.encoding["_FillValue"] = dtype.type(MISSING_INT)
    return ds


def _spread(da: xr.DataArray) -> xr.DataArray:
    n = da.notnull().sum("seed")
    std = da.std("seed", ddof=1, skipna=True) if da.sizes["seed"] > 1 else xr.full_like(da.isel(seed=0), np.nan)
    return std.where(n > 1)


def aggregate_retention(paths: Iterable, geometries: Sequence[str] | None = None) -> xr.Dataset:
    """``retention.nc`` from the run files at ``paths`` (geometry order from ``geometries``)."""
    runs = _open(paths)
    ref = runs[0]
    for r in runs[1:]:
        if r.sizes["time"] != ref.sizes["time"] or not np.allclose(r["t_star"].values, ref["t_star"].values):
            raise ValueError(
                f"run {r['geometry'].item()} k_c={r['k_c'].item()} seed={r['seed'].item()} has another time axis; "
                "runs of one sweep must share L, duration and sampling"
            )
    parts = [_sweep_point(r, _RETENTION_VARS) for r in runs]
    ds = xr.combine_by_coords(parts, data_vars="all", coords="minimal", compat="no_conflicts", combine_attrs="drop", join="outer")
    ds = _order(ds, geometries)
    ds = ds.swap_dims({"time": "t_star"})
    t_star = ds["t_star"].values
    ret = ds["retention"]
    final = ret.isel(t_star=-1, drop=True)
    ds["final_retention"] = final
    for name, level in (("t50_star", 0.5), ("t10_star", 0.1)):
        ds[name] = xr.apply_ufunc(
            crossing_time, t_star, ret, level, input_core_dims=[["t_star"], ["t_star"], []], vectorize=True,
        )
    ds["retention_mean"] = ret.mean("seed", skipna=True)
    ds["retention_std"] = _spread(ret)
    for name in ("final_retention", "t50_star", "t10_star"):
        ds[f"{name}_mean"] = ds[name].mean("seed", skipna=True)
        ds[f"{name}_std"] = _spread(ds[name])
    ds = ds.assign_coords(L=float(ref["L"]), d=float(ref["d"]))
    variables.annotate(ds)
    ds.attrs = io.provenance_attrs(
        "tpmsflow retention of powder in TPMS unit cells",
        n_runs=len(runs),
        spread="sample standard deviation over packing seeds (ddof = 1); NaN with a single seed",
        t50_t10="first crossing of retention 0.5 / 0.1, linear between samples; NaN if never reached",
        missing=_MISSING_NOTE,
    )
    return _missing_as_fill(ds)


def aggregate_kinematics(paths: Iterable, geometries: Sequence[str] | None = None) -> xr.Dataset:
    """``kinematics.nc`` from the run files at ``paths``: slabs and histograms at the snapshots."""
    runs = _open(paths)
    n_slab = max(r.sizes["slab"] for r in runs)
    n_shell = max(r.sizes["shell_slab"] for r in runs)
    parts = []
    for r in runs:
        sub = _sweep_point(r, _KINEMATIC_VARS)
        pad = {}
        if sub.sizes["slab"] < n_slab:
            pad["slab"] = (0, n_slab - sub.sizes["slab"])
        if sub.sizes["shell_slab"] < n_shell:
            pad["shell_slab"] = (0, n_shell - sub.sizes["shell_slab"])
        if pad:
            sub = sub.pad(pad, constant_values=np.nan)  # only the float slab variables carry these dims
        parts.append(sub)
    ds = xr.combine_by_coords(parts, data_vars="all", coords="minimal", compat="no_conflicts", combine_attrs="drop", join="outer")
    ds = _order(ds, geometries)
    ds = ds.assign_coords(L=float(runs[0]["L"]), d=float(runs[0]["d"]))
    for name in ("overlap_bin_bounds", "force_bin_bounds"):
        ds[name] = runs[0][name].reset_coords(drop=True)
    variables.annotate(ds)
    ds.attrs = io.provenance_attrs(
        "tpmsflow kinematics and contact statistics at the snapshot times",
        n_runs=len(runs),
        slab="free particles with |y| < d/2, padded with NaN beyond slab_count",
        missing=_MISSING_NOTE,
    )
    return _missing_as_fill(ds)
