"""The tables of a data release (``results/paper/README.md``) from its committed run files.

``python -m tpmsflow.release results/paper --config config/paper.yaml`` reads every run file
under ``results/paper/runs/`` and rewrites, in ``results/paper/README.md``, the text between
the marker lines ``<!-- BEGIN name -->`` and ``<!-- END name -->`` for

- ``runs``: one row per run (powder count N0, final retention, t50*, t10*, arrested or drained,
  largest overlap, wall time, particle-steps/s, threads, CPU, git revision);
- ``missing``: the runs of the config that have no file yet;
- ``paper``: every number the paper's text states (:mod:`tpmsflow.paper`) beside ours, with a
  verdict.

Everything else in the README is left as written. The README is written atomically.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import numpy as np
import xarray as xr

from . import config as cfgmod
from . import paper, params
from .aggregate import crossing_time
from .plotting import GEOMETRY_LABELS

#: agreement of one final retention with the paper's stated value, until replicas measure the
#: run-to-run spread at 100 d: within 0.5 percentage points or 25 % of the paper's value
AGREE_ABS, AGREE_REL = 0.005, 0.25


def run_row(path: Path) -> dict:
    """The release's numbers of one run file."""
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    t = ds["t_star"].values
    r = ds["retention"].values
    L = float(ds["L"])
    vz = ds["slab_vz"].values
    arrest = float(ds["arrested_t_star"])
    # the largest overlap at the snapshots, as the paper reads it off its histograms: the upper
    # edge of the highest occupied bin (inf if a contact lies beyond the last bin)
    snap_overlap = float("nan")
    if "overlap_hist" in ds:
        hist = ds["overlap_hist"].values.sum(axis=0)
        occupied = np.nonzero(hist)[0]
        if int(ds["overlap_overflow"].values.sum()) > 0:
            snap_overlap = float("inf")
        elif occupied.size:
            snap_overlap = float(ds["overlap_bin_bounds"].values[occupied[-1], 1])
    reason = str(ds.attrs.get("stop_reason", "completed"))
    status = {"arrested": f"arrested at t* = {arrest:.2f}", "empty": f"empty at t* = {arrest:.2f}"}.get(
        reason, "drained to the end" if r[-1] < 0.5 else "ran to the end")
    return {
        "geometry": str(ds["geometry"].values), "k_c": params.kc_to_kj(float(ds["k_c"])), "seed": int(ds["seed"]),
        "L_over_d": L / float(ds["d"]), "n0": int(ds["n_powder_initial"]), "final": float(r[-1]),
        "t50": crossing_time(t, r, 0.5), "t10": crossing_time(t, r, 0.1), "status": status,
        "arrested": reason == "arrested",
        "max_overlap": float(np.nanmax(ds["max_overlap_over_d"].values)),
        "snapshot_max_overlap": snap_overlap,
        "peak_speed": float(np.nanmax(np.abs(vz))) / params.velocity_scale(L) if np.isfinite(vz).any() else float("nan"),
        "wall": float(ds.attrs.get("wall_time_s", np.nan)),
        "rate": float(ds.attrs.get("particle_steps_per_s", np.nan)),
        "threads": int(ds.attrs.get("n_threads", -1)), "cpu": str(ds.attrs.get("cpu", "not recorded")),
        "git": str(ds.attrs.get("git_revision", "unknown")), "file": path.name,
        "resumed": int(ds.attrs.get("resumed_from_checkpoint", 0)),
        "t_star": t, "retention": r,
    }


def onset_t_star(t: np.ndarray, r: np.ndarray) -> float:
    """Onset of the rapid discharge: the first t* at which the evacuation rate −dR/dt* (between
    samples) reaches half its largest value; NaN if nothing leaves."""
    rate = -np.diff(r) / np.diff(t)
    if not np.any(rate > 0):
        return float("nan")
    i = int(np.nonzero(rate >= 0.5 * rate.max())[0][0])
    return float(t[i])


def _hms(s: float) -> str:
    if not math.isfinite(s):
        return "n/a"
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _f(v: float, fmt: str) -> str:
    return "n/a" if not math.isfinite(v) else format(v, fmt)


def runs_table(rows: list[dict]) -> str:
    head = ("| geometry | k_c [kJ m-3] | seed | N0 | final retention [%] | t50* | t10* | end of run "
            "| max δ/d | wall time [h:mm:ss] | particle-steps/s | threads | CPU | git revision |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        lines.append(
            f"| {GEOMETRY_LABELS.get(r['geometry'], r['geometry'])} | {r['k_c']:g} | {r['seed']} | {r['n0']} | "
            f"{100 * r['final']:.2f} | {_f(r['t50'], '.3f')} | {_f(r['t10'], '.3f')} | {r['status']} | "
            f"{r['max_overlap']:.4f} | {_hms(r['wall'])}{' (resumed)' if r['resumed'] else ''} | "
            f"{r['rate']:.3g} | {r['threads']} | {r['cpu']} | {r['git']} |")
    return "\n".join(lines)


def missing_list(cfg: dict, rows: list[dict]) -> str:
    have = {(r["geometry"], cfgmod.kc_label(r["k_c"]), r["seed"]) for r in rows}
    todo = [(g, cfgmod.kc_label(k), s) for g, k, s in cfgmod.run_cases(cfg)
            if (g, cfgmod.kc_label(k), s) not in have]
    if not todo:
        return f"All {len(have)} runs of the config are here."
    items = ", ".join(f"{GEOMETRY_LABELS.get(g, g)} {k} (seed {s})" for g, k, s in todo)
    return (f"{len(have)} of {len(have) + len(todo)} runs are here; still to run ({len(todo)}, k_c in "
            f"kJ m-3): {items}. `snakemake -n --configfile config/paper.yaml` lists the same.")


def _verdict_value(ours: float, stated: float) -> str:
    diff = ours - stated
    ok = abs(diff) <= max(AGREE_ABS, AGREE_REL * stated)
    return f"{'agrees' if ok else 'differs'} ({100 * diff:+.2f} pp)"


def _tolerance_verdict(diff: float, tol: float, unit: str = "") -> str:
    """'agrees' or 'differs' with the difference and the criterion, e.g. 'differs (+0.42 t*,
    criterion within 0.25)'."""
    word = "agrees" if abs(diff) <= tol else "differs"
    return f"{word} ({diff:+.2f}{unit}; criterion: within {tol:g}{unit})"


def paper_table(rows: list[dict]) -> str:
    by_case = {(r["geometry"], round(r["k_c"], 6)): r for r in rows if r["seed"] == rows[0]["seed"]}
    lines = ["| statement of the paper (L = 100 d) | paper | tpmsflow | verdict |", "|---|---|---|---|"]

    def name(g):
        return GEOMETRY_LABELS.get(g, g)

    for (g, k), r in sorted(by_case.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        for op, v in paper.statements_of_final(g, k):
            ours = r["final"]
            if op == "=":
                verdict = _verdict_value(ours, v)
                text = f"final retention, {name(g)}, k_c = {k:g}"
            else:
                ok = ours > v if op == ">" else ours < v
                verdict = "agrees" if ok else "differs"
                text = f"final retention {'above' if op == '>' else 'below'} {100 * v:g} %, {name(g)}, k_c = {k:g}"
            lines.append(f"| {text} | {op if op != '=' else ''}{100 * v:g} % | {100 * ours:.2f} % | {verdict} |")
    onsets, text = paper.STATEMENTS["onset_t_star_schwarz_p"]
    for kc, v in onsets.items():
        r = by_case.get(("schwarz_p", float(kc)))
        if r is not None:
            ours = onset_t_star(r["t_star"], r["retention"])
            lines.append(f"| Schwarz-P, k_c = {kc}: onset of the rapid discharge (evacuation rate at half its "
                         f"peak) | t* = {v:g} | t* = {_f(ours, '.2f')} | "
                         f"{_tolerance_verdict(ours - v, 0.5)} |")
    v, text = paper.STATEMENTS["gyroid_dynamics_before_t_star"]
    for (g, k), r in sorted(by_case.items()):
        if g == "gyroid":
            at = float(np.interp(v, r["t_star"], r["retention"]))
            ok = at - r["final"] <= 0.05
            lines.append(f"| Gyroid, k_c = {k:g}: retention at t* = 2 within 5 pp of its final value | yes | "
                         f"{100 * at:.1f} % at t* = 2, {100 * r['final']:.1f} % at the end | "
                         f"{'agrees' if ok else 'differs'} |")
    v, text = paper.STATEMENTS["t10_star_schwarz_p_cohesionless"]
    for (g, k), r in sorted(by_case.items()):  # the statement covers k_c = 0 to 25 kJ m-3
        if g == "schwarz_p" and k <= 25.0:
            lines.append(f"| {text}: k_c = {k:g} | t* = {v:g} | t* = {_f(r['t10'], '.2f')} | "
                         f"{_tolerance_verdict(r['t10'] - v, 0.25)} |")
    for kc, order in paper.ORDER.items():
        have = [g for g in order if (g, float(kc)) in by_case]
        if len(have) >= 2:
            ours = sorted(have, key=lambda g: by_case[(g, float(kc))]["final"])
            lines.append(f"| order of final retention at k_c = {kc} (of those run) | {' < '.join(map(name, have))} "
                         f"| {' < '.join(map(name, ours))} | {'agrees' if ours == have else 'differs'} |")
    for kc, key in ((0.0, "max_overlap_cohesionless"), (35.0, "max_overlap_cohesive")):
        v, text = paper.STATEMENTS[key]
        have = [r for (g, k), r in by_case.items() if k == kc]
        if have:
            snap = max(r["snapshot_max_overlap"] for r in have)
            worst = max(r["max_overlap"] for r in have)
            ok = snap <= v * 1.25 if kc == 0.0 else snap <= v
            lines.append(f"| {text} | {100 * v:g} % of d | {100 * snap:.2f} % of d at the six snapshots "
                         f"(histogram bins of 0.02 % d), {100 * worst:.2f} % over all samples "
                         f"({', '.join(name(r['geometry']) for r in have)}) | {'agrees' if ok else 'differs'} "
                         f"{'(criterion: within 25 % above)' if kc == 0.0 else '(criterion: never above)'} |")
    speeds, text = paper.STATEMENTS["peak_speed"]
    text = text.replace("|", r"\|")  # |v_z| inside a Markdown table cell
    for g, v in speeds.items():
        r = by_case.get((g, 0.0))
        if r is not None and math.isfinite(r["peak_speed"]):
            lines.append(f"| {text}: {name(g)}, k_c = 0, at the snapshots | {v:g} | {r['peak_speed']:.2f} | "
                         f"{_tolerance_verdict(100 * (r['peak_speed'] - v) / v, 10.0, ' %')} |")
    v, text = paper.STATEMENTS["powder_count"]
    n0 = {r["geometry"]: r["n0"] for r in by_case.values()}
    if n0:
        lo, hi = min(n0.values()), max(n0.values())
        lines.append(f"| {text} (4-5.5 x 10^5 across geometries) | ~{v:.0e} | {lo} - {hi} | "
                     f"{'agrees' if 4e5 <= lo and hi <= 5.5e5 else 'differs'} |")
    return "\n".join(lines)


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with the lines between ``<!-- BEGIN name -->`` and ``<!-- END name -->`` replaced."""
    pat = re.compile(rf"(<!-- BEGIN {name} -->\n)(?:.*?\n)?(<!-- END {name} -->)", re.S)
    if not pat.search(text):
        raise ValueError(f"README has no '<!-- BEGIN {name} -->' ... '<!-- END {name} -->' block")
    return pat.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(2), text)


def main(argv=None):
    ap = argparse.ArgumentParser(description="rewrite the generated tables of a data release's README")
    ap.add_argument("release", type=Path, help="the release folder, e.g. results/paper")
    ap.add_argument("--config", default="config/paper.yaml")
    a = ap.parse_args(argv)
    cfg = cfgmod.load(a.config)
    paths = sorted((a.release / "runs").glob("*.nc"))
    if not paths:
        raise SystemExit(f"no run files under {a.release / 'runs'}")
    order = {(g, cfgmod.kc_label(k)): i for i, (g, k) in enumerate(cfgmod.kc_cases(cfg))}
    rows = sorted((run_row(p) for p in paths),
                  key=lambda r: (order.get((r["geometry"], cfgmod.kc_label(r["k_c"])), 1e9), r["seed"]))
    readme = a.release / "README.md"
    text = readme.read_text()
    for name, body in (("runs", runs_table(rows)), ("missing", missing_list(cfg, rows)),
                       ("paper", paper_table(rows))):
        text = replace_block(text, name, body)
    tmp = readme.with_name(".README.md.tmp")
    tmp.write_text(text)
    tmp.replace(readme)
    print(f"{readme}: {len(rows)} runs")


if __name__ == "__main__":
    main()
