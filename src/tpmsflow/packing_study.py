"""How the packing's overlap tolerance changes a cohesive discharge: the measurement behind
:data:`tpmsflow.packing.OVERLAP_TOL`.

For each tolerance and packing seed: a packing relaxed until its largest overlap is below the
tolerance (:func:`tpmsflow.packing.make_packing`), its structure (contact number z, Q6), a cell
carved from it, and one discharge at a cohesive k_c with the settings of a config (by default
``config/config.yaml``: L = 30 d, early stop on). Writes ``<out>.nc`` (one row per tolerance x
seed x geometry) and ``<out>.md`` (the table, mean and spread per tolerance)::

    python -m tpmsflow.packing_study --out results/packing_tolerance \\
        --tolerances 2e-3 1e-4 1e-6 --seeds 1 2 3 --geometries gyroid schwarz_p --k-c 35
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np
import xarray as xr

from . import config as cfgmod
from . import io, packing, params, tpms
from .discharge import run_discharge

log = logging.getLogger("packing_study")


def make_packing(cfg: dict, seed: int, tol: float, threads: int = 1):
    """The packing of one row (L, d, φ from ``cfg``) and its wall time [s]."""
    d = float(cfg["particle"]["diameter"])
    t0 = time.perf_counter()
    pk = packing.make_packing(float(cfg["L_over_d"]) * d, d, cfg["particle"]["phi"], seed, overlap_tol=tol,
                              n_threads=threads, progress_every=0)
    return pk, time.perf_counter() - t0


def run_case(cfg: dict, geometry: str, k_c_kj: float, seed: int, tol: float, threads: int = 1,
             pk=None, t_pack=float("nan")) -> dict:
    """One row: packing at ``tol`` [d] (or ``pk``, made so), structure, cell, discharge at
    ``k_c_kj`` [kJ m-3]."""
    d = float(cfg["particle"]["diameter"])
    if pk is None:
        pk, t_pack = make_packing(cfg, seed, tol, threads)
    cell = tpms.carve(pk, geometry, cfg["shell"]["rule"], cfg["shell"]["thickness_over_d"] * d,
                      cfg["shell"]["side"])
    settings = cfgmod.run_settings(cfg).replace(threads=threads, progress_interval=1e9)
    ds = run_discharge(cell, settings, params.kc_to_si(k_c_kj), log=lambda line: log.debug(line))
    ret = ds["retention"].values
    return {
        "overlap_tol": tol, "seed": seed, "geometry": geometry, "k_c": params.kc_to_si(k_c_kj),
        "max_overlap_over_d": float(pk.attrs["max_overlap_over_d"]),
        "contact_number_z": float(pk.attrs["contact_number_z"]),
        "q6_global": float(pk.attrs["q6_global"]), "q6_local_mean": float(pk.attrs["q6_local_mean"]),
        "relax_iterations": int(pk.attrs["relax_iterations"]), "packing_wall_time": t_pack,
        "n_powder_initial": int(ds["n_powder_initial"]), "final_retention": float(ret[-1]),
        "arrested_t_star": float(ds["arrested_t_star"]), "discharge_wall_time": float(ds["wall_time"]),
    }


_UNITS = {
    "overlap_tol": ("1", "largest overlap allowed by the packing's relaxation, over d"),
    "max_overlap_over_d": ("1", "largest overlap of the packing over all pairs, over d"),
    "contact_number_z": ("1", "pairs closer than 1.001 d per particle (periodic box)"),
    "q6_global": ("1", "Steinhardt global bond order Q6 (bonds < 1.2 d)"),
    "q6_local_mean": ("1", "Steinhardt local bond order q6, mean over particles (bonds < 1.2 d)"),
    "relax_iterations": ("1", "FIRE iterations of the relaxation"),
    "packing_wall_time": ("s", "wall time of the packing"),
    "n_powder_initial": ("1", "powder particles in the carved cell"),
    "final_retention": ("1", "retention at the end of the run"),
    "arrested_t_star": ("1", "normalised time of the early stop (NaN: ran to the end)"),
    "discharge_wall_time": ("s", "wall time of the discharge run"),
    "k_c": ("J m-3", "SJKR cohesion energy density"),
}


def to_dataset(rows: list[dict], cfg: dict) -> xr.Dataset:
    ds = xr.Dataset({k: ("case", np.array([r[k] for r in rows])) for k in rows[0]})
    for k, (u, ln) in _UNITS.items():
        if k in ds:
            ds[k].attrs.update(units=u, long_name=ln)
    ds["seed"].attrs.update(units="1", long_name="packing seed")
    ds["geometry"].attrs.update(units="1", long_name="TPMS cell")
    ds.attrs = io.provenance_attrs(
        "tpmsflow: cohesive retention against the packing's overlap tolerance",
        L_over_d=float(cfg["L_over_d"]), config=json.dumps(cfg, sort_keys=True),
        git_revision=io.git_revision())
    return ds


def table(ds: xr.Dataset) -> str:
    """The Markdown table of the study: one row per case, then mean ± sample std per tolerance."""
    L = ds.attrs.get("L_over_d")
    lines = [f"Cells at L = {L:g} d, settings of the config (early stop on); retention at the end of the run.",
             "", "| geometry | k_c [kJ m-3] | tolerance [d] | seed | largest overlap [d] | z | Q6 | <q6> "
             "| powder N0 | final retention [%] | arrested at t* |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for i in range(ds.sizes["case"]):
        r = {k: ds[k].values[i] for k in ds.data_vars}
        lines.append(f"| {r['geometry']} | {params.kc_to_kj(r['k_c']):g} | {r['overlap_tol']:.0e} | {r['seed']} | "
                     f"{r['max_overlap_over_d']:.2e} | {r['contact_number_z']:.3f} | {r['q6_global']:.4f} | "
                     f"{r['q6_local_mean']:.4f} | {r['n_powder_initial']} | {100 * r['final_retention']:.2f} | "
                     f"{r['arrested_t_star']:.2f} |")
    lines += ["", "| geometry | k_c [kJ m-3] | tolerance [d] | seeds | z (mean) | final retention [%], mean ± std |",
              "|---|---|---|---|---|---|"]
    g, k, t = ds["geometry"].values, ds["k_c"].values, ds["overlap_tol"].values
    for key in dict.fromkeys(zip(g, k, t)):
        sel = (g == key[0]) & (k == key[1]) & (t == key[2])
        fr = 100 * ds["final_retention"].values[sel]
        sd = f"{fr.std(ddof=1):.2f}" if sel.sum() > 1 else "n/a"
        lines.append(f"| {key[0]} | {params.kc_to_kj(key[1]):g} | {key[2]:.0e} | {int(sel.sum())} | "
                     f"{ds['contact_number_z'].values[sel].mean():.3f} | {fr.mean():.2f} ± {sd} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="config/config.yaml", help="settings of the runs (YAML)")
    ap.add_argument("--out", default="results/packing_tolerance", help="output stem (.nc and .md)")
    ap.add_argument("--tolerances", type=float, nargs="+", default=[2e-3, 1e-4, 1e-6], help="[d]")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--geometries", nargs="+", default=["gyroid", "schwarz_p"])
    ap.add_argument("--k-c", type=float, default=35.0, help="cohesion [kJ m-3]")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    logging.getLogger("tpmsflow.packing").setLevel(logging.WARNING)
    cfg = cfgmod.load(a.config)
    cases = [(g, s, t) for t in a.tolerances for s in a.seeds for g in a.geometries]
    rows, t0, made = [], time.perf_counter(), {}
    for i, (g, s, t) in enumerate(cases):
        if (s, t) not in made:  # one packing per seed and tolerance, shared by the geometries
            made = {(s, t): make_packing(cfg, s, t, a.threads)}
        pk, t_pack = made[(s, t)]
        rows.append(run_case(cfg, g, a.k_c, s, t, a.threads, pk=pk, t_pack=t_pack))
        el = time.perf_counter() - t0
        r = rows[-1]
        log.info("[%d/%d] %s tol %.0e seed %d: z = %.3f, N0 = %d, final retention %.2f %%; elapsed %.0f s, "
                 "ETA %.0f s", i + 1, len(cases), g, t, s, r["contact_number_z"], r["n_powder_initial"],
                 100 * r["final_retention"], el, el / (i + 1) * (len(cases) - i - 1))
    ds = to_dataset(rows, cfg)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    io.write_netcdf(ds, out.with_suffix(".nc"))
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text(table(ds))
    tmp.replace(out.with_suffix(".md"))
    log.info("wrote %s.nc and %s.md", out, out)


if __name__ == "__main__":
    main()
