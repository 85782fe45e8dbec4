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

from . import paper, params  # noqa: E402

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
    return f"$k_c$ = {params.kc_to_kj(float(k_c)):g} kJ m$^{{-3}}$"


def _band(ax, x, mean, std, **kw):
    (line,) = ax.plot(x, mean, **kw)
    if std is not None and np.any(np.isfinite(std)):
        ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.25, lw=0)
    return line


#: marker of a paper statement on a final retention: a value, a lower bound, an upper bound
_STATED_MARKER = {"=": "*", ">": "^", "<": "v"}


def _is_paper_scale(ds: xr.Dataset) -> bool:
    """The paper's published values are drawn only beside runs at its cell size, L = 100 d."""
    return abs(float(ds["L"]) / float(ds["d"]) - paper.L_OVER_D) < 0.5


def _arrest_t_star(ds: xr.Dataset, **sel) -> float:
    """Earliest early stop t* over the seeds of one case that stopped with powder inside
    (arrested; a run stopped because its cell was empty drained); NaN: none arrested."""
    if "arrested_t_star" not in ds:
        return float("nan")
    v = ds["arrested_t_star"].sel(**sel).values
    kept = ds["final_retention"].sel(**sel).values > 0
    v = v[np.isfinite(v) & kept]
    return float(v.min()) if v.size else float("nan")


def _retention_panels(ds: xr.Dataset, curves, title: str) -> Figure:
    """``curves``: (legend text, mean, std, arrest t* or NaN, paper's statement or None)."""
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), constrained_layout=True)
    x = ds["t_star"].values
    t_end = float(x[-1])
    marked = set()
    for text, mean, std, t_arr, stated in curves:
        for ax in axes:
            line = _band(ax, x, mean, std, label=text)
            c = line.get_color()
            if np.isfinite(t_arr):
                y = float(np.interp(t_arr, x, mean))
                ax.plot([t_arr], [y], marker="|", ms=12, mew=2, color=c,
                        label=None if "arrest" in marked or ax is axes[1] else "early stop (arrested)")
                marked.add("arrest")
            if stated is not None:
                op, v = stated
                mk = _STATED_MARKER[op]
                ax.plot([t_end], [v], marker=mk, ms=9, ls="none", mfc="none", mec=c, clip_on=False,
                        label=None if "paper" in marked or ax is axes[1] else "paper's text (L = 100 d)")
                marked.add("paper")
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


def _has_run(da: xr.DataArray) -> bool:
    return bool(np.any(np.isfinite(da.values)))


def plot_retention_vs_time(ds: xr.Dataset, geometry: str) -> Figure:
    """Paper Fig. 5: retention vs t* in one geometry, one curve per k_c (band: spread over seeds);
    early stops and, at L = 100 d, the paper's stated final retentions marked."""
    g = ds.sel(geometry=geometry)
    at_scale = _is_paper_scale(ds)
    curves = [(kc_kj(k), g["retention_mean"].sel(k_c=k).values, g["retention_std"].sel(k_c=k).values,
               _arrest_t_star(g, k_c=k), paper.stated_final(geometry, params.kc_to_kj(k)) if at_scale else None)
              for k in g["k_c"].values if _has_run(g["retention_mean"].sel(k_c=k))]
    return _retention_panels(ds, curves, f"{GEOMETRY_LABELS.get(geometry, geometry)}: retention vs time")


def plot_retention_by_geometry(ds: xr.Dataset, k_c: float) -> Figure:
    """Paper Fig. 6a/6b: retention vs t* at one k_c [J m-3], one curve per geometry."""
    g = ds.sel(k_c=k_c)
    at_scale = _is_paper_scale(ds)
    curves = [(GEOMETRY_LABELS.get(str(n), str(n)), g["retention_mean"].sel(geometry=n).values,
               g["retention_std"].sel(geometry=n).values, _arrest_t_star(g, geometry=n),
               paper.stated_final(str(n), params.kc_to_kj(k_c)) if at_scale else None)
              for n in g["geometry"].values if _has_run(g["retention_mean"].sel(geometry=n))]
    return _retention_panels(ds, curves, f"retention by geometry, {kc_kj(k_c)}")


def plot_retention_vs_kc(ds: xr.Dataset) -> Figure:
    """Paper Fig. 6c: final retention vs k_c, one line per geometry, log y, error bars = seed spread.

    Filled markers: runs that drained to the end; open markers: runs stopped early as arrested
    (any seed). At L = 100 d the paper's stated values are drawn as stars (a value), triangles
    (a bound: above / below)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.4), constrained_layout=True)
    kc_all = ds["k_c"].values
    at_scale = _is_paper_scale(ds)
    marked = set()
    for n in ds["geometry"].values:
        mean = ds["final_retention_mean"].sel(geometry=n).values
        std = ds["final_retention_std"].sel(geometry=n).values
        ok = np.isfinite(mean)
        if not ok.any():
            continue
        kc = params.kc_to_kj(kc_all[ok])
        yerr = np.where(np.isfinite(std[ok]), std[ok], 0.0)
        eb = ax.errorbar(kc, mean[ok], yerr=yerr, marker="o", capsize=3, label=GEOMETRY_LABELS.get(str(n), str(n)))
        c = eb[0].get_color()
        arr = np.array([np.isfinite(_arrest_t_star(ds, geometry=n, k_c=k)) for k in kc_all[ok]])
        if arr.any():
            ax.plot(kc[arr], mean[ok][arr], "o", ms=9, mfc="white", mec=c, zorder=3,
                    label=None if "arrest" in marked else "arrested (early stop)")
            marked.add("arrest")
        if at_scale:
            for k in params.kc_to_kj(kc_all):
                stated = paper.stated_final(str(n), k)
                if stated is None:
                    continue
                mk = _STATED_MARKER[stated[0]]
                ax.plot([k], [stated[1]], mk, ms=10, mfc="none", mec=c, mew=1.2,
                        label=None if "paper" in marked else "paper's text (L = 100 d)")
                marked.add("paper")
    # the y axis from the decade of the smallest value drawn (never below half a particle)
    floor = 0.5 / max(float(np.nanmax(ds["n_powder_initial"].values)), 1.0)
    drawn = [y for line in ax.get_lines() for y in np.asarray(line.get_ydata(), float)
             if np.isfinite(y) and y > 0]
    low = 10.0 ** np.floor(np.log10(min(drawn))) if drawn else floor
    ax.set_yscale("log", nonpositive="mask")
    ax.set_ylim(max(floor, low), 1.5)
    ax.set_xlabel("$k_c$ [kJ m$^{-3}$]")
    ax.set_ylabel(label(ds["final_retention"]))
    t_end = float(ds["t_star"].values[-1])
    L = float(ds["L"]) / float(ds["d"])
    ax.set_title(f"final retention at $t^*$ = {t_end:.3g}, L = {L:g} d")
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
