"""The speed-vs-error study: what each fidelity knob costs and what it changes in the answer.

One knob at a time is moved away from the default config (the *base*), every other knob staying
at its default; each setting is run for every case (geometry x k_c) and packing seed of the
study. Errors are measured against the knob's *reference* (its finest value, see :data:`KNOBS`),
beside the noise floor: the seed-to-seed spread of the reference.

Knobs (config ``speed_vs_error`` lists the values; the config's own value is added to a list that
lacks it, so the base is always a row):

- ``dt`` [s], finest = smallest;
- ``L_over_d`` [1], finest = largest (a bigger cell is closer to the paper's 100 d);
- ``skin_over_d`` [1], finest = smallest (the skin changes only which pairs are listed, never the
  contact law, so its "error" is round-off amplified by the chaotic flow);
- ``early_stop_window_t_star`` [1], finest = longest window;
- ``early_stop_ke_ratio`` [1], finest = smallest kinetic-energy threshold;
- ``shell_rule``: ``level_set`` (the paper's rule, the reference) or ``distance``.
- ``sleep_speed_over_sqrt_gd`` [1], finest = 0 (sleeping particles off, the engine's default;
  see ``tpmsflow.dem.Simulation``).

The two early-stop knobs cost no extra runs: the stop rule of :func:`tpmsflow.discharge.run_discharge`
reads only the retention samples (evacuated count, kinetic energy, particles inside), so a run
with a looser criterion is exactly the conservative run (longest window, smallest threshold,
label :data:`EARLY_STOP_SOURCE`) cut at the first sample where the looser criterion holds. It
always holds there no later than the conservative one: if no particle left for the long window, none
left for the shorter one, and a KE below the small threshold is below the larger one.
:func:`replay_early_stop` does that cut (its wall time is the conservative run's elapsed wall time at
that sample); ``tests/test_speed_vs_error.py`` checks it against a real early-stopped run.

Metrics per run: t50* and t10* (first crossing of retention 0.5 and 0.1, linear between samples,
NaN if never), final retention, and the retention curve on the common t* grid. Per (setting,
geometry, k_c) the seed means are compared with the reference's: absolute differences of t50*,
t10*, final retention, and the L2 (root-mean-square over the t* grid) distance of the mean curves.

Noise floor: two standard errors of a difference of two n-seed means with the reference's spread,
``2 sqrt(2/n) s_ref``, with s_ref the sample standard deviation over seeds of the reference (for
the curve: the RMS over t* of the pointwise seed spread). A setting is *within the noise floor*
for a metric when its error is at most that; a setting that reaches a level (t50, t10) in some
seeds but not in others, or where the reference does not, is not.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from . import io, params, variables
from .aggregate import crossing_time
from .config import ConfigError, kc_label, validate
from .discharge import early_stop_reason

#: knob -> (config path, finest-value rule, unit, file label format, description)
KNOBS = {
    "dt": (("run", "dt"), "min", "s", "dt{:g}us", "time step"),
    "L_over_d": (("L_over_d",), "max", "1", "L{:g}", "cube edge L / d"),
    "skin_over_d": (("run", "skin_over_d"), "min", "1", "skin{:g}", "neighbour skin / d"),
    "early_stop_window_t_star": (("early_stop", "window_t_star"), "max", "1", "window{:g}",
                                 "early-stop window (t*)"),
    "early_stop_ke_ratio": (("early_stop", "kinetic_energy_ratio"), "min", "1", "ke{:g}",
                            "early-stop KE threshold (m g d per particle)"),
    "shell_rule": (("shell", "rule"), "level_set", "-", "shell_{}", "shell rule"),
    "sleep_speed_over_sqrt_gd": (("run", "sleep_speed_over_sqrt_gd"), "min", "1", "sleep{:g}",
                                 "sleep speed / sqrt(g d) (0: off)"),
}
#: knobs evaluated by replaying the early stop on one conservative run
REPLAYED = ("early_stop_window_t_star", "early_stop_ke_ratio")
#: label of the conservative early-stop run the replays are cut from
EARLY_STOP_SOURCE = "early_stop_ref"
BASE = "base"
METRICS = ("t50_star", "t10_star", "final_retention", "l2_distance")


def _get(cfg, path):
    for p in path:
        cfg = cfg[p]
    return cfg


def _set(cfg, path, value):
    for p in path[:-1]:
        cfg = cfg[p]
    cfg[path[-1]] = value


def _label(knob: str, value) -> str:
    fmt = KNOBS[knob][3]
    return fmt.format(value * 1e6) if knob == "dt" else fmt.format(value)


def _reference_value(knob: str, values):
    rule = KNOBS[knob][1]
    if rule == "min":
        return min(values)
    if rule == "max":
        return max(values)
    return rule


@dataclass
class Setting:
    """One configuration of the study: a label, its overrides of the base, and how it is made."""

    label: str
    overrides: dict = field(default_factory=dict)  # knob -> value
    source: str | None = None  # replayed from this run's label, or None: a run of its own


@dataclass
class Plan:
    """What the study runs: settings (unique configurations) and rows (knob, value) of the table."""

    settings: dict  # label -> Setting
    rows: list  # (knob, value, setting label, is_reference, is_base)
    base_values: dict  # knob -> the default config's value
    study: dict  # the resolved config["speed_vs_error"] with the chosen grid's knob lists

    def runs(self) -> list[str]:
        """Labels of the settings that need discharge runs (not replays)."""
        return [k for k, s in self.settings.items() if s.source is None]

    def run_files(self, root: str = "results/speed_vs_error/runs") -> dict:
        """``(setting label, geometry, k_c label, seed) -> run file`` for every run of the study
        (the workflow's layout: ``<root>/<setting>/<geometry>_kc<k_c>_seed<seed>.nc``)."""
        st = self.study
        return {
            (label, g, kc_label(k), int(s)): f"{root}/{label}/{g}_kc{kc_label(k)}_seed{s}.nc"
            for label in self.runs() for g in st["geometries"] for k in st["k_c"] for s in st["seeds"]
        }

    def config_of(self, config: dict, label: str) -> dict:
        """The full, validated config of setting ``label`` (the base config with its overrides and
        the study's run length, sampling, cases; dumps off, one snapshot at the end)."""
        cfg = copy.deepcopy({k: v for k, v in config.items() if k != "speed_vs_error"})
        st = self.study
        cfg["geometries"] = list(st["geometries"])
        cfg["k_c"] = list(st["k_c"])
        cfg["seeds"] = list(st["seeds"])
        cfg["replicates"] = {"seeds": [], "k_c": {}}  # the study's seeds are its own
        cfg["run"]["time_unit"] = "t_star"
        cfg["run"]["duration"] = st["duration_t_star"]
        cfg["run"]["sample_interval"] = st["sample_interval_t_star"]
        cfg["early_stop"]["enabled"] = True
        cfg["snapshots_t_star"] = [st["duration_t_star"]]
        cfg.setdefault("dumps", {})["every_samples"] = 0
        cfg["figures"] = {"detail_geometries": [], "detail_k_c": []}
        for knob, value in self.settings[label].overrides.items():
            _set(cfg, KNOBS[knob][0], value)
        try:
            return validate(cfg)
        except ConfigError as exc:
            raise ConfigError(f"speed_vs_error setting {label!r}: {exc}") from None


def plan(config: dict) -> Plan:
    """The study's settings and table rows from a validated config (its ``speed_vs_error`` section)."""
    st = copy.deepcopy(config["speed_vs_error"])
    grid = st["grid"]
    knobs = st[grid]
    st["knobs"] = knobs
    base_values = {k: _get(config, KNOBS[k][0]) for k in KNOBS}
    settings = {BASE: Setting(BASE, {}, EARLY_STOP_SOURCE)}
    es = {k: _reference_value(k, knobs[k]) for k in REPLAYED}
    settings[EARLY_STOP_SOURCE] = Setting(EARLY_STOP_SOURCE, dict(es), None)
    rows = []
    for knob in KNOBS:
        values = list(knobs[knob])
        base = base_values[knob]
        if not any(_same(v, base) for v in values):
            values.append(base)  # the config's own value is always a row: the base
        if knob == "shell_rule" and "level_set" not in values:
            values.append("level_set")  # the reference rule
        ref = _reference_value(knob, values)
        for v in values:
            if _same(v, base):
                label = BASE
            else:
                label = _label(knob, v)
                settings[label] = Setting(label, {knob: v}, EARLY_STOP_SOURCE if knob in REPLAYED else None)
            rows.append((knob, v, label, _same(v, ref), _same(v, base)))
    return Plan(settings, rows, base_values, st)


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return math.isclose(float(a), float(b), rel_tol=1e-9)


# --- early-stop replay --------------------------------------------------------------------------

def replay_early_stop(run: xr.Dataset, window_t_star: float, ke_ratio: float) -> xr.Dataset:
    """``run`` as :func:`tpmsflow.discharge.run_discharge` would have returned it with early-stop
    window ``window_t_star`` and threshold ``ke_ratio`` (retention, counts, kinetic energy, cost):
    the same loop over the samples, cut at the first sample where the criterion holds.

    ``run`` must have been made with a criterion at least as conservative (longer window, lower
    threshold); a replay that would stop later than ``run`` did is refused (ValueError).
    """
    s = json.loads(run.attrs["settings"])
    d, dt = s["d"], s["dt"]
    T = params.time_scale(s["L"])
    mass = params.particle_mass(d, s["density"])
    window_steps = int(round(window_t_star * T / dt))
    steps = np.rint(run["time"].values / dt).astype(np.int64)
    n_total = int(steps[-1])
    n_in = run["n_inside"].values
    n_ev = run["n_evacuated"].values
    ke = run["kinetic_energy"].values
    arrested = run["arrested"].values
    last_ev, last_step, stop = -1, 0, None
    for i, ev in enumerate(steps):
        if arrested[i]:
            break  # the source run stopped before: the criterion was checked up to here
        if n_ev[i] != last_ev:
            last_ev, last_step = n_ev[i], ev
        if ev < n_total and early_stop_reason(int(n_in[i]), int(ev - last_step), float(ke[i]),
                                              window_steps, ke_ratio, mass, d):
            stop = i
            break
    src_stop = int(np.argmax(arrested)) - 1 if arrested.any() else None
    if src_stop is not None and stop is None:
        raise ValueError(
            f"replay with window {window_t_star} t*, KE ratio {ke_ratio} would run past the source run's "
            f"stop at t* = {steps[src_stop] * dt / T:.4g}; the source must be the more conservative run"
        )
    out = run[["retention", "n_inside", "n_evacuated", "kinetic_energy", "elapsed_wall_time",
               "cumulative_particle_steps", "arrested", "n_powder_initial"]].copy(deep=True)
    if stop is not None:
        for name in ("retention", "n_inside", "n_evacuated", "kinetic_energy", "elapsed_wall_time",
                     "cumulative_particle_steps"):
            out[name].values[stop + 1:] = out[name].values[stop]
        out["arrested"].values[:] = 0
        out["arrested"].values[stop + 1:] = 1
        out["wall_time"] = float(run["elapsed_wall_time"].values[stop])
        out["particle_steps"] = int(run["cumulative_particle_steps"].values[stop])
        out["arrested_t_star"] = float(steps[stop] * dt / T)
    else:
        out["wall_time"] = float(run["wall_time"])
        out["particle_steps"] = int(run.attrs["particle_steps"])
        out["arrested_t_star"] = np.nan
    out.attrs = dict(run.attrs, stop_reason=("completed" if stop is None else
                                             ("empty" if n_in[stop] == 0 else "arrested")))
    return out


# --- collection and metrics ---------------------------------------------------------------------

def _t_grid(study: dict) -> np.ndarray:
    n = int(round(study["duration_t_star"] / study["sample_interval_t_star"]))
    return np.arange(n + 1) * study["sample_interval_t_star"]


def _run_record(ds: xr.Dataset, grid: np.ndarray) -> dict:
    t, r = ds["t_star"].values, ds["retention"].values
    # a run's clock is whole steps and whole sample intervals: it may end a fraction of a step
    # from the grid's end (np.interp holds the last value there); more than half a sample is a bug
    if t[-1] < grid[-1] - 0.5 * (grid[1] - grid[0]):
        raise ValueError(f"run ends at t* = {t[-1]:.4g}, before the study's t* = {grid[-1]:.4g}")
    return {
        "curve": np.interp(grid, t, r),
        "t50_star": crossing_time(t, r, 0.5),
        "t10_star": crossing_time(t, r, 0.1),
        "final_retention": float(r[-1]),
        "wall_time": float(ds["wall_time"]),
        "particle_steps": float(ds["particle_steps"]) if "particle_steps" in ds
        else float(ds.attrs["particle_steps"]),
    }


def collect(plan_: Plan, paths: dict, open_run=None) -> xr.Dataset:
    """The study Dataset from run files ``paths[(setting label, geometry, k_c label, seed)]``.

    Replayed settings are cut from their source run (:func:`replay_early_stop`).
    """
    if open_run is None:
        def open_run(p):
            from .integrity import read_input

            return read_input(p, "run")
    st = plan_.study
    grid = _t_grid(st)
    geoms, kcs, seeds = list(st["geometries"]), [float(k) for k in st["k_c"]], [int(s) for s in st["seeds"]]
    labels = list(plan_.settings)
    shape = (len(labels), len(geoms), len(kcs), len(seeds))
    out = {m: np.full(shape, np.nan) for m in ("t50_star", "t10_star", "final_retention", "wall_time",
                                                "particle_steps")}
    curves = np.full(shape + (len(grid),), np.nan)
    for ig, g in enumerate(geoms):
        for ik, k in enumerate(kcs):
            for js, seed in enumerate(seeds):
                cache = {}
                for il, label in enumerate(labels):
                    s = plan_.settings[label]
                    src = s.source or label
                    if src not in cache:
                        cache[src] = open_run(paths[(src, g, kc_label(k), seed)])
                    ds = cache[src]
                    if s.source is not None:
                        w = plan_.settings[label].overrides.get("early_stop_window_t_star",
                                                                plan_.base_values["early_stop_window_t_star"])
                        e = plan_.settings[label].overrides.get("early_stop_ke_ratio",
                                                                plan_.base_values["early_stop_ke_ratio"])
                        ds = replay_early_stop(ds, w, e)
                    rec = _run_record(ds, grid)
                    curves[il, ig, ik, js] = rec.pop("curve")
                    for m, v in rec.items():
                        out[m][il, ig, ik, js] = v
    dims = ("setting", "geometry", "k_c", "seed")
    ds = xr.Dataset(
        {m: (dims, v) for m, v in out.items()} | {"retention": (dims + ("t_star",), curves)},
        coords={"setting": labels, "geometry": geoms, "k_c": params.kc_to_si(np.array(kcs)), "seed": seeds,
                "t_star": grid,
                "replayed": ("setting", np.array([plan_.settings[x].source is not None for x in labels], np.int8))},
    )
    ds["particle_steps_per_s"] = ds["particle_steps"] / ds["wall_time"]
    _errors(ds, plan_)
    variables.annotate(ds)
    ds.attrs = io.provenance_attrs(
        "tpmsflow speed-vs-error study: one knob at a time away from the default config",
        grid=st["grid"],
        base=json.dumps(plan_.base_values, sort_keys=True),
        knobs=json.dumps(st["knobs"], sort_keys=True),
        reference="per knob: smallest dt, largest L/d, smallest skin, longest early-stop window, "
                  "smallest KE threshold, shell rule level_set",
        noise_floor="2 sqrt(2/n) x the reference's sample standard deviation over the n packing seeds "
                    "(two standard errors of a difference of two n-seed means)",
        early_stop_replay=f"early-stop settings are cut from the {EARLY_STOP_SOURCE!r} runs "
                          "(tpmsflow.speed_vs_error.replay_early_stop)",
    )
    return ds


def _mean_or_nan(a: np.ndarray) -> tuple[float, bool]:
    """Mean over seeds, and whether all seeds are finite (False: some or all never reached)."""
    finite = np.isfinite(a)
    if finite.all():
        return float(a.mean()), True
    return float("nan"), False


def _errors(ds: xr.Dataset, plan_: Plan) -> None:
    rows = plan_.rows
    n_rows, ng, nk = len(rows), ds.sizes["geometry"], ds.sizes["k_c"]
    idx = {lab: i for i, lab in enumerate(ds["setting"].values)}
    err = {m: np.full((n_rows, ng, nk), np.nan) for m in METRICS}
    noise = {m: np.full((n_rows, ng, nk), np.nan) for m in METRICS}
    within = {m: np.zeros((n_rows, ng, nk), np.int8) for m in METRICS}
    ref_label = []
    for r, (knob, _value, label, _is_ref, _is_base) in enumerate(rows):
        ref = next(lab for (kn, _v, lab, is_ref, _b) in rows if kn == knob and is_ref)
        ref_label.append(ref)
        a, b = idx[label], idx[ref]
        for ig in range(ng):
            for ik in range(nk):
                n = ds.sizes["seed"]
                factor = 2.0 * math.sqrt(2.0 / n) if n > 1 else float("nan")
                for m in ("t50_star", "t10_star", "final_retention"):
                    xa = ds[m].values[a, ig, ik]
                    xb = ds[m].values[b, ig, ik]
                    ma, fa = _mean_or_nan(xa)
                    mb, fb = _mean_or_nan(xb)
                    nz = factor * (float(np.std(xb, ddof=1)) if n > 1 else float("nan"))
                    noise[m][r, ig, ik] = nz
                    if fa and fb:
                        err[m][r, ig, ik] = abs(ma - mb)
                        within[m][r, ig, ik] = int(err[m][r, ig, ik] <= nz)
                    else:  # never reached in all seeds of both: consistent; mixed: not
                        within[m][r, ig, ik] = int(np.isnan(xa).all() and np.isnan(xb).all())
                ca = ds["retention"].values[a, ig, ik]
                cb = ds["retention"].values[b, ig, ik]
                err["l2_distance"][r, ig, ik] = float(np.sqrt(np.mean((ca.mean(0) - cb.mean(0)) ** 2)))
                spread = float(np.sqrt(np.mean(np.var(cb, axis=0, ddof=1)))) if n > 1 else float("nan")
                noise["l2_distance"][r, ig, ik] = factor * spread
                within["l2_distance"][r, ig, ik] = int(err["l2_distance"][r, ig, ik] <= factor * spread)
    dims = ("row", "geometry", "k_c")
    for m in METRICS:
        ds[f"{m}_error"] = (dims, err[m])
        ds[f"{m}_noise"] = (dims, noise[m])
        ds[f"{m}_within_noise"] = (dims, within[m])
    ds.coords["knob"] = ("row", [r[0] for r in rows])
    ds.coords["value"] = ("row", [str(r[1]) for r in rows])
    ds.coords["row_setting"] = ("row", [r[2] for r in rows])
    ds.coords["row_reference"] = ("row", ref_label)
    ds.coords["is_reference"] = ("row", np.array([r[3] for r in rows], np.int8))
    ds.coords["is_default"] = ("row", np.array([r[4] for r in rows], np.int8))
    wall = ds["wall_time"].sum(("geometry", "k_c", "seed"))
    steps = ds["particle_steps"].sum(("geometry", "k_c", "seed"))
    ds["setting_wall_time"] = wall
    ds["setting_particle_steps"] = steps
    ds["setting_particle_steps_per_s"] = steps / wall
    w_row = np.array([float(wall.values[idx[r[2]]]) for r in rows])
    w_ref = np.array([float(wall.values[idx[x]]) for x in ref_label])
    ds["speedup_vs_reference"] = ("row", w_ref / w_row)
    ds["speedup_vs_default"] = ("row", float(wall.values[idx[BASE]]) / w_row)


# --- report -------------------------------------------------------------------------------------

def _fmt_value(knob, value):
    if knob == "dt":
        return f"{float(value) * 1e6:g} µs"
    return str(value) if knob == "shell_rule" else f"{float(value):g}"


def markdown(ds: xr.Dataset) -> str:
    """The study's markdown report: a summary table per knob, then the per-case errors."""
    geoms = [str(g) for g in ds["geometry"].values]
    kcs = [float(k) for k in ds["k_c"].values]
    cases = [(g, k) for g in geoms for k in kcs]
    n_seeds = ds.sizes["seed"]
    lines = [
        "# Speed against error",
        "",
        f"Generated by `snakemake --cores 2 speed_vs_error` (grid `{ds.attrs.get('grid')}`; "
        f"{ds.attrs.get('history', '')}; {ds.attrs.get('source', '')}). "
        f"{int((ds['replayed'] == 0).sum()) * ds.sizes['geometry'] * ds.sizes['k_c'] * ds.sizes['seed']} runs, "
        f"{float(ds['wall_time'].where(ds['replayed'] == 0).sum()) / 60:.0f} min of single-thread wall time "
        "in all. One knob at a time is moved "
        "away from the default config (`config/config.yaml`); every setting is run for "
        f"{len(cases)} cases ({', '.join(geoms)} x k_c = {', '.join(f'{params.kc_to_kj(k):g}' for k in kcs)} kJ m-3) "
        f"and {n_seeds} packing seeds, to t* = {float(ds['t_star'].values[-1]):g}. "
        "Errors are |difference of seed means| against the knob's reference (R: finest value); "
        "the noise floor is 2 sqrt(2/n) x the reference's seed-to-seed standard deviation. "
        "Wall time: sum over all runs of the setting, one thread each (two runs side by side on the "
        "2-core machine). Early-stop settings are cut from one conservative run (exact, see "
        "`tpmsflow.speed_vs_error`). D marks the default config's value.",
        "",
        "## Summary",
        "",
        "Worst case over the cases of error / noise floor (≤ 1: within the noise floor); `n/r`: the "
        "level is reached neither by the setting nor by the reference.",
        "",
        "| knob | value | | wall [s] | × vs R | × vs D | 10⁹ p-steps | Mp-steps/s | t50* | t10* | final retention | L² curve | within noise |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    setting_idx = {str(s): i for i, s in enumerate(ds["setting"].values)}
    for r in range(ds.sizes["row"]):
        knob = str(ds["knob"].values[r])
        value = str(ds["value"].values[r])
        label = str(ds["row_setting"].values[r])
        mark = ("R" if ds["is_reference"].values[r] else "") + ("D" if ds["is_default"].values[r] else "")
        si = setting_idx[label]
        cells = []
        all_in = True
        for m in METRICS:
            e = ds[f"{m}_error"].values[r]
            nz = ds[f"{m}_noise"].values[r]
            w = ds[f"{m}_within_noise"].values[r]
            all_in &= bool(w.all())
            with np.errstate(invalid="ignore", divide="ignore"):
                # a zero noise floor (every seed the same, e.g. all empty) with zero error is 0
                ratio = np.where(np.isfinite(e), np.where(nz > 0, e / nz, np.where(e == 0, 0.0, np.inf)),
                                 np.nan)
            if np.isfinite(ratio).any():
                worst = float(np.nanmax(ratio))
                cells.append(f"{worst:.2f}" + ("" if w.all() else " ✗"))
            else:
                cells.append("n/r" if w.all() else "mixed ✗")
        lines.append(
            f"| {knob} | {_fmt_value(knob, value)} | {mark} | {float(ds['setting_wall_time'].values[si]):.0f} | "
            f"{float(ds['speedup_vs_reference'].values[r]):.2f} | {float(ds['speedup_vs_default'].values[r]):.2f} | "
            f"{float(ds['setting_particle_steps'].values[si]) / 1e9:.2f} | "
            f"{float(ds['setting_particle_steps_per_s'].values[si]) / 1e6:.2f} | " + " | ".join(cells)
            + f" | {'yes' if all_in else 'no'} |"
        )
    lines += ["", "## Per case", "",
              "Error (noise floor) per case; t in t*, retention as a fraction. Mean of the reference in "
              "the R row.", ""]
    head = "| knob | value | " + " | ".join(f"{g} k_c={params.kc_to_kj(k):g}: {m}" for g, k in cases
                                            for m in ("t50*", "t10*", "final", "L²")) + " |"
    lines += [head, "|---|---|" + "---:|" * (4 * len(cases))]
    for r in range(ds.sizes["row"]):
        knob = str(ds["knob"].values[r])
        label = str(ds["row_setting"].values[r])
        si = setting_idx[label]
        cells = []
        for g, k in cases:
            ig, ik = geoms.index(g), kcs.index(k)
            for m in METRICS:
                e = float(ds[f"{m}_error"].values[r, ig, ik])
                nz = float(ds[f"{m}_noise"].values[r, ig, ik])
                if ds["is_reference"].values[r] and m != "l2_distance":
                    v = ds[m].values[si, ig, ik]
                    cells.append(f"{np.mean(v):.3g}" if np.isfinite(v).all() else "n/r")
                elif math.isfinite(e):
                    cells.append(f"{e:.3g} ({nz:.2g})")
                else:
                    cells.append("n/r" if ds[f"{m}_within_noise"].values[r, ig, ik] else "mixed")
        lines.append(f"| {knob} | {_fmt_value(knob, ds['value'].values[r])} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(ds: xr.Dataset, path_png, path_pdf=None) -> None:
    """Error against wall time: rows = metrics, columns = cases; one point per (knob, value) (the
    default value a star), y = error / noise floor on a log axis (the grey band, <= 1, is within
    the noise floor; errors below 1 % of it, exact zeros included, sit on the bottom line)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    floor = 1e-2
    geoms = [str(g) for g in ds["geometry"].values]
    kcs = [float(k) for k in ds["k_c"].values]
    cases = [(g, k) for g in geoms for k in kcs]
    names = {"t50_star": "t50*", "t10_star": "t10*", "final_retention": "final retention",
             "l2_distance": "L² curve distance"}
    knobs = list(dict.fromkeys(str(k) for k in ds["knob"].values))
    colours = {k: f"C{i}" for i, k in enumerate(knobs)}
    setting_idx = {str(s): i for i, s in enumerate(ds["setting"].values)}
    fig, axes = plt.subplots(len(METRICS), len(cases), figsize=(3.2 * len(cases), 2.6 * len(METRICS)),
                             squeeze=False, constrained_layout=True)
    for c, (g, k) in enumerate(cases):
        ig, ik = geoms.index(g), kcs.index(k)
        for m_i, m in enumerate(METRICS):
            ax = axes[m_i, c]
            ax.axhspan(floor, 1.0, color="0.88", zorder=0)
            ax.axhline(1.0, color="0.5", lw=0.6, ls="--", zorder=0)
            drawn = 0
            for r in range(ds.sizes["row"]):
                e = float(ds[f"{m}_error"].values[r, ig, ik])
                nz = float(ds[f"{m}_noise"].values[r, ig, ik])
                if not math.isfinite(e) or ds["is_reference"].values[r]:
                    continue  # the reference's own error is 0 by definition; n/r or mixed: table
                ratio = e / nz if nz > 0 else (0.0 if e == 0 else np.inf)
                y = min(max(ratio, floor), 1e4)
                knob = str(ds["knob"].values[r])
                si = setting_idx[str(ds["row_setting"].values[r])]
                wall = float(ds["wall_time"].values[si, ig, ik].sum())
                default = bool(ds["is_default"].values[r])
                ax.plot(wall, y, "*" if default else "o", color=colours[knob], ms=7 if default else 4,
                        mec="k" if default else colours[knob], mew=0.5)
                if not default:
                    ax.annotate(_fmt_value(knob, ds["value"].values[r]), (wall, y), fontsize=6,
                                xytext=(2, 2), textcoords="offset points")
                drawn += 1
            if not drawn:
                ax.text(0.5, 0.5, "level not reached\n(see the table)", transform=ax.transAxes,
                        ha="center", va="center", fontsize=7, color="0.4")
            ax.set_yscale("log")
            ax.set_ylim(floor / 1.5, 1e4)
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
            if m_i == 0:
                ax.set_title(f"{g}, k_c = {params.kc_to_kj(k):g} kJ m$^{{-3}}$", fontsize=8)
            if c == 0:
                ax.set_ylabel(f"{names[m]}: error / noise floor [1]", fontsize=8)
            if m_i == len(METRICS) - 1:
                ax.set_xlabel(f"wall time of {ds.sizes['seed']} runs [s]", fontsize=8)
            ax.tick_params(labelsize=7)
    handles = [plt.Line2D([], [], ls="", marker="o", color=colours[k], label=KNOBS[k][4]) for k in knobs]
    handles.append(plt.Rectangle((0, 0), 1, 1, color="0.88", label="within the noise floor"))
    handles.append(plt.Line2D([], [], ls="", marker="*", color="0.6", mec="k", ms=7,
                              label="default value"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=7)
    fig.suptitle("Speed against error: one knob at a time away from the default config; error against "
                 f"each knob's finest value over the seed-to-seed noise floor (bottom line: ≤ {floor:g})",
                 fontsize=9)
    from .plotting import save

    save(fig, *(p for p in (path_png, path_pdf) if p))
