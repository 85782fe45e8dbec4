# Helpers of the rules: the sweep's closed sets, input functions and parameter lookups.
# The config has been validated (and its defaults filled) by the Snakefile before this runs.

import math
import re
from pathlib import Path

from snakemake.exceptions import WorkflowError

from tpmsflow.config import (
    BOOKKEEPING_RUN_KEYS,
    kc_cases,
    kc_label,
    run_cases,
    run_settings,
)
from tpmsflow import speed_vs_error as sve
from tpmsflow.params import kc_to_si

RESULTS = config["results_dir"].rstrip("/")


def res(path):
    """``path`` under the sweep's results_dir."""
    return f"{RESULTS}/{path}"


GEOMETRIES = list(config["geometries"])
# the sweep's (geometry, k_c label) pairs: one k_c list for all geometries or one per geometry
CASES = [(g, kc_label(k)) for g, k in kc_cases(config)]
KC_KJ = {kc_label(k): float(k) for _, k in sorted(kc_cases(config), key=lambda c: c[1])}
L_LABEL = kc_label(config["L_over_d"])
# every run: (geometry, k_c label, seed), the replicates' extra seeds included
RUNS = [(g, kc_label(k), str(s)) for g, k, s in run_cases(config)]
SEEDS = list(dict.fromkeys(s for _, _, s in RUNS))
SHELL_RULE = config["shell"]["rule"]
MATPLOTLIBRC = str(Path(workflow.basedir) / "workflow" / "matplotlibrc")

# the speed-vs-error study (workflow/rules/speed_vs_error.smk): its settings and their configs
SVE = sve.plan(config)
SVE_CONFIGS = {label: SVE.config_of(config, label) for label in SVE.settings}
SVE_RUNS = SVE.runs()
# every value a wildcard may take, main sweep and study together
ALL_GEOMETRIES = sorted(set(GEOMETRIES) | set(config["speed_vs_error"]["geometries"]))
ALL_KC = sorted(set(KC_KJ) | {kc_label(k) for k in config["speed_vs_error"]["k_c"]})
ALL_L = sorted({L_LABEL} | {kc_label(c["L_over_d"]) for c in SVE_CONFIGS.values()})
ALL_SEEDS = sorted(set(SEEDS) | {str(s) for s in config["speed_vs_error"]["seeds"]})
ALL_SHELLS = sorted({SHELL_RULE} | {c["shell"]["rule"] for c in SVE_CONFIGS.values()})


def sort_keys(value):
    """``value`` with every mapping's keys sorted: Snakemake compares params by their text, so a
    config reordered (not changed) must not re-run anything."""
    if isinstance(value, dict):
        return {k: sort_keys(value[k]) for k in sorted(value)}
    return value


def detail_geometries():
    """Geometries that get per-run figures (config figures.detail_geometries, empty = all)."""
    return list(config["figures"]["detail_geometries"]) or GEOMETRIES


def detail_kc_labels():
    """k_c labels that get per-run figures (config figures.detail_k_c, empty = all)."""
    chosen = config["figures"]["detail_k_c"]
    return [kc_label(k) for k in chosen] if chosen else list(KC_KJ)


def list_packings():
    return expand(res("packings/L{L}_seed{seed}.nc"), L=L_LABEL, seed=SEEDS)


def list_cells():
    cells = dict.fromkeys((g, s) for g, _, s in RUNS)
    return [f"{RESULTS}/cells/{g}_L{L_LABEL}_seed{s}_{SHELL_RULE}.nc" for g, s in cells]


def list_runs():
    return [f"{RESULTS}/runs/{g}_kc{kc}_L{L_LABEL}_seed{s}.nc" for g, kc, s in RUNS]


def list_aggregated_runs():
    """The runs the aggregates and figures are made from: every run of the sweep, or with
    aggregate_existing_runs only those whose files exist (a partial data release)."""
    runs = list_runs()
    if config["aggregate_existing_runs"]:
        runs = [r for r in runs if Path(r).exists()]
        if not runs:
            raise WorkflowError(
                f"aggregate_existing_runs: no run file exists yet under {RESULTS}/runs/"
            )
    return runs


def aggregated_cases():
    """(geometry, k_c label) pairs with at least one aggregated run."""
    runs = set(list_aggregated_runs())
    return [
        (g, kc)
        for g, kc in CASES
        if any(
            f"{RESULTS}/runs/{g}_kc{kc}_L{L_LABEL}_seed{s}.nc" in runs for s in SEEDS
        )
    ]


def list_intermediates():
    """Packings and cells as targets of `all` (config rebuild_intermediates), so a deleted one
    is re-made; a data release that commits its runs without them sets it false."""
    if not config["rebuild_intermediates"]:
        return []
    return list_packings() + list_cells()


def list_figures():
    cases = aggregated_cases()
    geometries = [g for g in GEOMETRIES if any(c[0] == g for c in cases)]
    kcs = [k for k in KC_KJ if any(c[1] == k for c in cases)]
    per_geometry = expand(
        res("figures/retention_vs_time_{geometry}.{ext}"),
        geometry=geometries,
        ext=["png", "pdf"],
    )
    per_kc = expand(
        res("figures/retention_by_geometry_kc{kc}.{ext}"),
        kc=kcs,
        ext=["png", "pdf"],
    )
    overview = expand(res("figures/retention_vs_kc.{ext}"), ext=["png", "pdf"])
    per_run = [
        f"{RESULTS}/figures/{kind}_{geometry}_kc{kc}.{ext}"
        for geometry, kc in cases
        if geometry in detail_geometries() and kc in detail_kc_labels()
        for kind in ("kinematics", "contact_histograms")
        for ext in ("png", "pdf")
    ]
    return per_geometry + per_kc + overview + per_run


def get_cell(wildcards):
    """The carved cell a discharge run starts from."""
    return expand(
        res("cells/{geometry}_L{L}_seed{seed}_{shell}.nc"),
        geometry=wildcards.geometry,
        L=wildcards.L,
        seed=wildcards.seed,
        shell=SHELL_RULE,
    )[0]


def discharge_geometry_regex():
    """The discharge rule's geometry wildcard. With rebuild_intermediates false, a run file that
    exists (a committed run) is not an output of the rule: a negative lookahead over the rest of
    the file name excludes it, so Snakemake reads it as a source file: no rerun trigger (a changed
    script or parameter, a newer cell, --forcerun) reaches it. To run it again, delete the file. Evaluated when the rule is parsed, after damaged
    files were set aside (a damaged run file is then missing, and re-made)."""
    alternatives = "|".join(ALL_GEOMETRIES)
    if config["rebuild_intermediates"]:
        return alternatives
    names = sorted(p.name for p in Path(RESULTS, "runs").glob("*.nc"))
    if not names:
        return alternatives
    excluded = "|".join(re.escape(n) for n in names)
    return rf"(?!(?:{excluded})$)(?:{alternatives})"


def get_seed(wildcards):
    """Packing seed of the job, as an integer."""
    return int(wildcards.seed)


def get_cell_length(wildcards):
    """Cube edge L [m] of the packing (its L wildcard is L / d)."""
    return float(wildcards.L) * float(config["particle"]["diameter"])


def get_shell_thickness(wildcards):
    """Shell thickness [m]."""
    return float(config["shell"]["thickness_over_d"]) * float(
        config["particle"]["diameter"]
    )


def get_kc_si(wildcards):
    """Cohesion energy density of the run [J m-3] (config k_c is in kJ m-3)."""
    return kc_to_si(KC_KJ[wildcards.kc])


def get_run_settings(wildcards):
    """Resolved SI settings of one discharge run, less the bookkeeping (threads come from the
    rule's threads, progress_interval from the config: neither may re-run a job)."""
    return run_settings(config).job_params()


def get_run_config(wildcards):
    """The full resolved config of one run, recorded in its NetCDF (only keys that affect it)."""
    keys = (
        "L_over_d",
        "particle",
        "shell",
        "material",
        "run",
        "early_stop",
        "snapshots_t_star",
        "histograms",
    )
    return run_record({k: config[k] for k in keys}, wildcards, KC_KJ[wildcards.kc])


def run_record(cfg, wildcards, k_c, **extra):
    """A run's recorded config: ``cfg`` without the run keys that only size or watch the job
    (BOOKKEEPING_RUN_KEYS: the job adds back what it used), plus the case (geometry, k_c
    [kJ m-3], seed) and ``extra``."""
    cfg = dict(cfg)
    cfg["run"] = {k: v for k, v in cfg["run"].items() if k not in BOOKKEEPING_RUN_KEYS}
    cfg.update(geometry=wildcards.geometry, k_c=k_c, seed=int(wildcards.seed), **extra)
    return sort_keys(cfg)


def estimate_powder_particles(L_over_d=None):
    """Rough powder count: half the cube at solid fraction phi (sizes resources only)."""
    L_over_d = config["L_over_d"] if L_over_d is None else L_over_d
    n_total = config["particle"]["phi"] * L_over_d**3 / (math.pi / 6.0)
    return 0.5 * n_total


def estimate_discharge_runtime(wildcards, threads):
    """Runtime resource of a discharge job [min], from the assumed throughput per thread."""
    cfg = SVE_CONFIGS[wildcards.setting] if hasattr(wildcards, "setting") else config
    settings = run_settings(cfg)
    steps = settings.duration / settings.dt
    rate = config["run"]["expected_particle_steps_per_s"] * threads
    n = estimate_powder_particles(cfg["L_over_d"])
    return int(math.ceil(1.5 * n * steps / rate / 60.0)) + 5


def estimate_memory_mb(wildcards):
    """mem_mb resource of a packing, carving or discharge job (its cell size from the L wildcard,
    or the study setting's)."""
    if hasattr(wildcards, "L"):
        L = float(wildcards.L)
    elif hasattr(wildcards, "setting"):
        L = float(SVE_CONFIGS[wildcards.setting]["L_over_d"])
    else:
        L = float(config["L_over_d"])
    n_total = 2.0 * estimate_powder_particles(L)
    return int(1000 + 5e-3 * n_total)


# --- the speed-vs-error study (workflow/rules/speed_vs_error.smk) ---------------------------


def sve_cell(wildcards):
    cfg = SVE_CONFIGS[wildcards.setting]
    return res("cells/{}_L{}_seed{}_{}.nc").format(
        wildcards.geometry,
        kc_label(cfg["L_over_d"]),
        wildcards.seed,
        cfg["shell"]["rule"],
    )


def sve_settings(wildcards):
    return run_settings(SVE_CONFIGS[wildcards.setting]).job_params()


def sve_run_config(wildcards):
    cfg = {
        k: v for k, v in SVE_CONFIGS[wildcards.setting].items() if k != "speed_vs_error"
    }
    return run_record(
        cfg, wildcards, float(wildcards.kc), speed_vs_error_setting=wildcards.setting
    )
