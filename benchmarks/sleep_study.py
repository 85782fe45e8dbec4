"""What sleeping particles cost in accuracy and save in time (issue 5): the speed-vs-error
study's own machinery (``tpmsflow.speed_vs_error``: plan, metrics, noise floor, table) on the
sleep knob alone, on the sweep's L = 30 d cells, with a partly arrested cohesion (k_c = 25
kJ/m3: most of the powder at rest while the rest erodes, where sleeping has room) beside the
study's k_c = 0 and 35 kJ/m3.

    python benchmarks/sleep_study.py --jobs 2          # -> results/sleep_study/sleep_study.md

Runs are single-threaded, ``--jobs`` side by side; finished runs are kept (a rerun only does the
missing ones). The cells must exist: ``snakemake --cores 2`` makes seeds 1 and 2, and
``snakemake --cores 2 results/cells/{schwarz_p,gyroid}_L30_seed3_level_set.nc`` the third
(54 runs, ~15 min on 2 cores on 2026-12-16).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def study_config(args):
    from tpmsflow import config as tconfig

    cfg = tconfig.load(ROOT / "config" / "config.yaml")
    st = cfg["speed_vs_error"]
    st.update(geometries=list(args.geometries), k_c=list(args.k_c), seeds=list(args.seeds),
              duration_t_star=args.duration, grid="small")
    run = cfg["run"]
    st["small"] = {"dt": [run["dt"]], "L_over_d": [cfg["L_over_d"]],
                   "skin_over_d": [run["skin_over_d"]],
                   "early_stop_window_t_star": [cfg["early_stop"]["window_t_star"]],
                   "early_stop_ke_ratio": [cfg["early_stop"]["kinetic_energy_ratio"]],
                   "shell_rule": [cfg["shell"]["rule"]],
                   "sleep_speed_over_sqrt_gd": list(args.values)}
    return tconfig.validate(cfg)


def _one(job):
    label, geometry, kc, seed, path, cell_path, cfg_l = job
    import xarray as xr

    from tpmsflow import io
    from tpmsflow.config import run_settings
    from tpmsflow.discharge import run_discharge

    settings = dict(run_settings(cfg_l), threads=1, progress_interval=1e9)
    with xr.open_dataset(cell_path) as cell:
        cell = cell.load()
    t0 = time.perf_counter()
    ds = run_discharge(cell, settings, float(kc) * 1e3, log=lambda m: None, config=cfg_l)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    io.write_netcdf(ds, path)
    return f"{label} {geometry} k_c={kc} seed {seed}: {time.perf_counter() - t0:.0f} s, " \
           f"retention {float(ds['retention'][-1]):.4f}, stop {ds.attrs.get('stop_reason')}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--values", type=float, nargs="+", default=[0.0, 0.003, 0.01],
                    help="sleep speeds over sqrt(g d) [1]; 0 (off) is the reference")
    ap.add_argument("--k-c", type=float, nargs="+", default=[0, 25, 35], help="[kJ m-3]")
    ap.add_argument("--geometries", nargs="+", default=["schwarz_p", "gyroid"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--duration", type=float, default=8.25, help="[t*]")
    ap.add_argument("--cells", default=str(ROOT / "results" / "cells"))
    ap.add_argument("--out", default=str(ROOT / "results" / "sleep_study"))
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    if 0.0 not in args.values:
        ap.error("--values must include 0 (sleeping off, the reference)")

    from tpmsflow import io
    from tpmsflow import speed_vs_error as sve
    from tpmsflow.config import kc_label

    cfg = study_config(args)
    plan = sve.plan(cfg)
    out = Path(args.out)
    paths = plan.run_files(root=str(out / "runs"))
    jobs = []
    for (label, g, kc, seed), path in paths.items():
        cell_path = Path(args.cells) / f"{g}_L{kc_label(cfg['L_over_d'])}_seed{seed}_{cfg['shell']['rule']}.nc"
        if not cell_path.exists():
            sys.exit(f"missing cell {cell_path}: run `snakemake --cores 2` (or its cells) first")
        if not Path(path).exists():
            jobs.append((label, g, kc, seed, path, str(cell_path), plan.config_of(cfg, label)))
    # the slow cases first, so that the workers finish together: the strongest cohesion
    # arrests early (last), the others by decreasing k_c (partial arrest runs longest)
    kmax = max(float(k) for k in args.k_c)
    jobs.sort(key=lambda j: (float(j[2]) == kmax, -float(j[2]), j[1]))
    print(f"{len(paths)} runs, {len(jobs)} to do, {args.jobs} at a time", flush=True)
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.jobs) as pool:
        for k, line in enumerate(pool.imap_unordered(_one, jobs), 1):
            print(f"[{k}/{len(jobs)}, {time.perf_counter() - t0:.0f} s] {line}", flush=True)
    ds = sve.collect(plan, paths)
    io.write_netcdf(ds, out / "sleep_study.nc")
    text = sve.markdown(ds)
    # the study's table, said of this script and without the rows of the knobs held fixed
    text = text.replace("Generated by `snakemake --cores 2 speed_vs_error` (grid `small`; ",
                        "Generated by `python benchmarks/sleep_study.py` (")
    fixed = [k for k in sve.KNOBS if k != "sleep_speed_over_sqrt_gd"]
    text = "\n".join(line for line in text.splitlines()
                     if not any(line.startswith(f"| {k} |") for k in fixed)) + "\n"
    md = out / "sleep_study.md"
    tmp = md.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(md)
    print(text)


if __name__ == "__main__":
    main()
