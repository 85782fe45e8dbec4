"""The paper's figures from the aggregated products. Each function takes a Dataset, returns a Figure.

Axis labels come from the variables' ``long_name``/``units`` attributes; the style comes from
``workflow/matplotlibrc`` (the figure scripts load it). Nothing here writes files.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from . import params  # noqa: E402

GEOMETRY_LABELS = {
    "schwarz_p": "Schwarz-P", "gyroid": "Gyroid", "diamond": "Diamond",
    "iwp": "I-WP", "frd": "F-RD", "i2y": "I2-Y",
}


def label(da: xr.DataArray, name: str | None = None) -> str:
    """Axis label from attributes: ``long_name [units]`` (units omitted when dimensionless)."""
    text = name or da.attrs.get("long_name", da.name or "")
    units = da.attrs.get("units", "")
    return text if units in ("", "1") else f"{text} [{units}]"


def kc_kj(k_c: float) -> str:
    """Legend text of a k_c value stored in J m-3."""
    return f"$k_c$ = {float(k_c) / 1e3:g} kJ m$^{{-3}}$"


def _band(ax, x, mean, std, **kw):
    (line,) = ax.plot(x, mean, **kw)
    if std is not None and np.any(np.isfinite(std)):
        ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.25, lw=0)
    return line


def _retention_panels(ds: xr.Dataset, curves, title: str) -> Figure:
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), constrained_layout=True)
    x = ds["t_star"].values
    for text, mean, std in curves:
        for ax in axes:
            _band(ax, x, mean, std, label=text)
    floor = 0.5 / max(float(np.nanmax(ds["n_powder_initial"].values)), 1.0)
    axes[1].set_yscale("log", nonpositive="mask")
    axes[1].set_ylim(floor, 1.5)
    axes[0].set_ylim(-0.02, 1.02)
    for ax in axes:
        ax.set_xlabel(label(ds["t_star"], "$t^* = t/\\sqrt{2L/g}$"))
        ax.set_ylabel(label(ds["retention"], "retention"))
    axes[0].legend(fontsize="small")
    axes[0].set_title("linear")
    axes[1].set_title("log")
    fig.suptitle(title)
    return fig


def plot_retention_vs_time(ds: xr.Dataset, geometry: str) -> Figure:
    """Paper Fig. 5: retention vs t* in one geometry, one curve per k_c (band: spread over seeds)."""
    g = ds.sel(geometry=geometry)
    curves = [(kc_kj(k), g["retention_mean"].sel(k_c=k).values, g["retention_std"].sel(k_c=k).values)
              for k in g["k_c"].values]
    return _retention_panels(ds, curves, f"{GEOMETRY_LABELS.get(geometry, geometry)}: retention vs time")


def plot_retention_by_geometry(ds: xr.Dataset, k_c: float) -> Figure:
    """Paper Fig. 6a/6b: retention vs t* at one k_c [J m-3], one curve per geometry."""
    g = ds.sel(k_c=k_c)
    curves = [(GEOMETRY_LABELS.get(str(n), str(n)), g["retention_mean"].sel(geometry=n).values,
               g["retention_std"].sel(geometry=n).values) for n in g["geometry"].values]
    return _retention_panels(ds, curves, f"retention by geometry, {kc_kj(k_c)}")


def plot_retention_vs_kc(ds: xr.Dataset) -> Figure:
    """Paper Fig. 6c: final retention vs k_c, one line per geometry, log y, error bars = seed spread."""
    fig, ax = plt.subplots(figsize=(5.5, 4.0), constrained_layout=True)
    kc = ds["k_c"].values / 1e3
    for n in ds["geometry"].values:
        mean = ds["final_retention_mean"].sel(geometry=n).values
        std = ds["final_retention_std"].sel(geometry=n).values
        yerr = np.where(np.isfinite(std), std, 0.0)
        ax.errorbar(kc, mean, yerr=yerr, marker="o", capsize=3, label=GEOMETRY_LABELS.get(str(n), str(n)))
    floor = 0.5 / max(float(np.nanmax(ds["n_powder_initial"].values)), 1.0)
    ax.set_yscale("log", nonpositive="mask")
    ax.set_ylim(floor, 1.5)
    ax.set_xlabel("$k_c$ [kJ m$^{-3}$]")
    ax.set_ylabel(label(ds["final_retention"]))
    t_end = float(ds["t_star"].values[-1])
    ax.set_title(f"final retention at $t^*$ = {t_end:.3g}")
    ax.legend(fontsize="small")
    return fig


def plot_kinematics(ds: xr.Dataset, geometry: str, k_c: float, seed: int | None = None) -> Figure:
    """Paper Fig. 8/9: v_z / sqrt(2 g L) of free particles on the y = 0 slab at each snapshot.

    Particles coloured by normalised v_z, shell particles in grey, one shared colour bar.
    """
    run = ds.sel(geometry=geometry, k_c=k_c)
    run = run.isel(seed=0) if seed is None else run.sel(seed=seed)
    L = float(ds["L"].values)
    a = 0.5 * L
    vscale = params.velocity_scale(L)
    vz = run["slab_vz"] / vscale
    vz.attrs = {"long_name": "$v_z/\\sqrt{2gL}$", "units": "1"}
    finite = np.abs(vz.values[np.isfinite(vz.values)])
    vmax = max(float(finite.max()) if finite.size else 0.0, 1e-3)
    n = run.sizes["snapshot"]
    ncol = 3 if n > 2 else n
    nrow = int(np.ceil(n / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol + 1.0, 3.3 * nrow + 0.4), squeeze=False,
                             constrained_layout=True, sharex=True, sharey=True)
    fig.get_layout_engine().set(h_pad=0.08, hspace=0.06)
    d = float(ds["d"].values)
    size = (72.0 * 2.6 * d / L) ** 2  # marker diameter [pt] ~ particle diameter on a ~2.6 inch wide panel
    sx, sz = run["shell_slab_x"].values, run["shell_slab_z"].values
    keep = np.isfinite(sx)
    sc = None
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.set_visible(False)
            continue
        ax.scatter(sx[keep] / L, sz[keep] / L, s=size, c="0.6", lw=0)
        x, z, v = run["slab_x"].values[j], run["slab_z"].values[j], vz.values[j]
        ok = np.isfinite(x)
        sc = ax.scatter(x[ok] / L, z[ok] / L, s=size, c=v[ok], cmap="coolwarm", vmin=-vmax, vmax=vmax, lw=0)
        ts = float(run["snapshot"].values[j])
        flag = " (arrested)" if int(run["snapshot_arrested"].values[j]) else ""
        ax.set_title(f"$t^*$ = {ts:g}{flag}", fontsize="medium")
        ax.set_aspect("equal")
        ax.set_xlim(-a / L, a / L)
        ax.set_ylim(-a / L, a / L)
    for ax in axes[-1]:
        ax.set_xlabel("$x/L$")
    for ax in axes[:, 0]:
        ax.set_ylabel("$z/L$")
    if sc is not None:
        fig.colorbar(sc, ax=axes, label=label(vz), shrink=0.9)
    fig.suptitle(f"{GEOMETRY_LABELS.get(geometry, geometry)}, {kc_kj(k_c)}: $v_z$ on the $y = 0$ plane")
    return fig


def plot_contact_histograms(ds: xr.Dataset, geometry: str, k_c: float, seed: int | None = None) -> Figure:
    """Paper Fig. 10/11: histograms of δ/d and |F|/F_g over all contacts, one colour per snapshot."""
    run = ds.sel(geometry=geometry, k_c=k_c)
    run = run.isel(seed=0) if seed is None else run.sel(seed=seed)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), constrained_layout=True)
    colours = plt.cm.viridis(np.linspace(0, 0.9, run.sizes["snapshot"]))
    for ax, hist, bins, name in (
        (axes[0], "overlap_hist", "overlap_bin_bounds", "$\\delta/d$"),
        (axes[1], "force_hist", "force_bin_bounds", "$|F|/F_g$"),
    ):
        edges = np.append(ds[bins].values[:, 0], ds[bins].values[-1, 1])
        for j, c in enumerate(colours):
            counts = run[hist].values[j].astype(float)
            ts = float(run["snapshot"].values[j])
            ax.stairs(np.where(counts > 0, counts, np.nan), edges, color=c, label=f"$t^*$ = {ts:g}")
        ax.set_yscale("log", nonpositive="mask")
        ax.set_xlabel(name)
        ax.set_ylabel(label(run[hist], "number of contacts"))
    axes[0].legend(fontsize="small")
    fig.suptitle(f"{GEOMETRY_LABELS.get(geometry, geometry)}, {kc_kj(k_c)}: contact statistics")
    return fig


def save(fig: Figure, *paths) -> None:
    """Save ``fig`` to each path (format from the suffix; written to a temporary name in the same
    folder, then renamed, so no half-written figure is left) and close it."""
    import os
    from pathlib import Path

    for p in paths:
        p = Path(p)
        tmp = p.with_name(f".{p.stem}.tmp{p.suffix}")
        fig.savefig(tmp)
        os.replace(tmp, p)
    plt.close(fig)
