"""Load and validate a sweep configuration against the packaged schema, ``tpmsflow/schemas/config.schema.yaml``.

:func:`validate` fills the schema's defaults into the config (in place), checks it, and raises
:class:`ConfigError` whose message names the offending key (``run.dt``, ``k_c[2]``, ...). The
Snakefile calls it before any job is scheduled; it also works on its own::

    from tpmsflow.config import load
    cfg = load("config/config.yaml")
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import yaml

from . import params

#: the schema, shipped inside the package (package data: found the same way by an editable install,
#: a wheel and the Snakefile)
SCHEMA_PATH = Path(__file__).resolve().parent / "schemas" / "config.schema.yaml"


#: ``run`` keys that only size or watch a job (threads, the throughput assumed for its runtime,
#: how often it checkpoints and logs): they change no result, so the workflow keeps them out of
#: every job's params and recorded config (changing them re-runs nothing); the job reads them
#: from the config itself
BOOKKEEPING_RUN_KEYS = ("threads", "expected_particle_steps_per_s", "checkpoint_interval", "progress_interval")


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def load_schema(path: str | Path | None = None) -> dict:
    """The config schema as a dict (from ``path`` or :data:`SCHEMA_PATH`)."""
    with open(path or SCHEMA_PATH) as fh:
        return yaml.safe_load(fh)


def _fill_defaults(cfg: dict, schema: dict) -> None:
    """Insert the schema's ``default`` for every absent key, recursing into objects."""
    for key, sub in schema.get("properties", {}).items():
        if key not in cfg and "default" in sub:
            cfg[key] = copy.deepcopy(sub["default"])
        if sub.get("type") == "object" and isinstance(cfg.get(key), dict):
            _fill_defaults(cfg[key], sub)


def _key(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "<top level>"


def _message(err) -> str:
    path = list(err.absolute_path)
    if err.validator == "additionalProperties":
        known = sorted(err.schema.get("properties", {}))
        extra = sorted(set(err.instance) - set(known))
        where = _key(path + [extra[0]]) if extra else _key(path)
        return f"config key {where!r}: unknown key (allowed here: {', '.join(known)})"
    if err.validator == "type":
        return f"config key {_key(path)!r}: {err.instance!r} is not of type {err.validator_value!r}"
    return f"config key {_key(path)!r}: {err.message}"


def _refuse_non_finite(value, path=()) -> None:
    """NaN passes every JSON-Schema bound (each comparison with it is false): refused here, and
    infinities with it, naming the key."""
    if isinstance(value, dict):
        for k, v in value.items():
            _refuse_non_finite(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _refuse_non_finite(v, path + (i,))
    elif isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"config key {_key(list(path))!r}: {value!r} is not a finite number; give a value")


def _duration_s(cfg: dict, value: float) -> float:
    if cfg["run"]["time_unit"] == "s":
        return float(value)
    L = cfg["L_over_d"] * cfg["particle"]["diameter"]
    return float(value) * params.time_scale(L)


def _check_consistency(cfg: dict) -> None:
    """Cross-key rules a JSON Schema cannot express."""
    run = cfg["run"]
    duration = _duration_s(cfg, run["duration"])
    interval = _duration_s(cfg, run["sample_interval"])
    if interval > duration:
        raise ConfigError(f"config key 'run.sample_interval': {run['sample_interval']} is longer than run.duration {run['duration']}")
    if interval < run["dt"]:
        raise ConfigError(f"config key 'run.sample_interval': shorter than one time step run.dt = {run['dt']} s")
    L = cfg["L_over_d"] * cfg["particle"]["diameter"]
    t_end_star = duration / params.time_scale(L)
    for i, ts in enumerate(cfg["snapshots_t_star"]):
        if ts > t_end_star * (1 + 1e-9):
            raise ConfigError(
                f"config key 'snapshots_t_star[{i}]': t* = {ts} is after the end of the run (t* = {t_end_star:.4g})"
            )
    kc = cfg["k_c"]
    if isinstance(kc, dict):
        for g in kc:
            if g not in cfg["geometries"]:
                raise ConfigError(f"config key 'k_c.{g}': geometry {g!r} is not in geometries {cfg['geometries']}")
        for g in cfg["geometries"]:
            if g not in kc:
                raise ConfigError(f"config key 'k_c': no list for geometry {g!r} (k_c is a per-geometry mapping "
                                  f"with entries {sorted(kc)}; give every geometry of geometries a list)")
        lists = {f"k_c.{g}": kc[g] for g in cfg["geometries"]}
    else:
        lists = {"k_c": kc}
    for key, values in lists.items():
        labels = [kc_label(k) for k in values]
        if len(set(labels)) != len(labels):
            raise ConfigError(f"config key {key!r}: values {values} are not distinct at the precision of file names")
    rep = cfg["replicates"]
    cases = {(g, kc_label(k)) for g, k in kc_cases(cfg)}
    for g, values in rep["k_c"].items():
        for i, k in enumerate(values):
            if (g, kc_label(k)) not in cases:
                raise ConfigError(f"config key 'replicates.k_c.{g}[{i}]': ({g}, {k:g} kJ m-3) is not a case of the "
                                  "sweep (geometries x k_c)")
    for i, s in enumerate(rep["seeds"]):
        if s in cfg["seeds"]:
            raise ConfigError(f"config key 'replicates.seeds[{i}]': seed {s} is already in seeds {cfg['seeds']}")
    if rep["k_c"] and not rep["seeds"]:
        raise ConfigError("config key 'replicates.seeds': replicates.k_c names cases but no extra seed is given")
    allowed = {"detail_geometries": list(cfg["geometries"]), "detail_k_c": kc_values(cfg)}
    for key, values in allowed.items():
        for i, v in enumerate(cfg["figures"][key]):
            if v not in values:
                sweep = "geometries" if key == "detail_geometries" else "k_c"
                raise ConfigError(f"config key 'figures.{key}[{i}]': {v!r} is not in {sweep} {values}")
    if cfg["shell"]["thickness_over_d"] >= cfg["L_over_d"] / 2:
        raise ConfigError("config key 'shell.thickness_over_d': the shell must be thinner than half the cell")


def validate(cfg: dict, schema: dict | str | Path | None = None) -> dict:
    """Fill defaults into ``cfg`` (in place), validate it, and return it; :class:`ConfigError` if bad."""
    import jsonschema

    if not isinstance(schema, dict):
        schema = load_schema(schema)
    if not isinstance(cfg, dict):
        raise ConfigError(f"config must be a mapping, got {type(cfg).__name__}")
    _fill_defaults(cfg, schema)
    _refuse_non_finite(cfg)
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(cfg), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        raise ConfigError(_message(errors[0]))
    _check_consistency(cfg)
    return cfg


def load(path: str | Path, schema: dict | str | Path | None = None) -> dict:
    """Read a YAML config file and :func:`validate` it."""
    with open(path) as fh:
        cfg = yaml.safe_load(fh) or {}
    return validate(cfg, schema)


def kc_cases(cfg: dict) -> list[tuple[str, float]]:
    """The sweep's (geometry, k_c [kJ m-3]) pairs, geometries in config order, each geometry's
    k_c in its list's order: ``k_c`` is one list for all geometries or a per-geometry mapping."""
    kc = cfg["k_c"]
    return [(g, float(k)) for g in cfg["geometries"] for k in (kc[g] if isinstance(kc, dict) else kc)]


def run_cases(cfg: dict) -> list[tuple[str, float, int]]:
    """Every run of the sweep as (geometry, k_c [kJ m-3], packing seed): each case of
    :func:`kc_cases` with every seed, then the replicates' cases with their extra seeds."""
    runs = [(g, k, int(s)) for g, k in kc_cases(cfg) for s in cfg["seeds"]]
    rep = cfg.get("replicates", {})
    labels = {g: {kc_label(k) for k in ks} for g, ks in rep.get("k_c", {}).items()}
    runs += [(g, k, int(s)) for g, k in kc_cases(cfg) if kc_label(k) in labels.get(g, ())
             for s in rep.get("seeds", [])]
    return runs


def kc_values(cfg: dict) -> list[float]:
    """Every k_c [kJ m-3] of the sweep (any geometry), ascending."""
    return sorted({k for _, k in kc_cases(cfg)})


def kc_label(k_c_kj: float) -> str:
    """File-name label of a k_c value given in kJ m-3: ``35`` -> ``"35"``, ``37.5`` -> ``"37.5"``."""
    v = float(k_c_kj)
    if math.isclose(v, round(v), abs_tol=1e-9):
        return str(int(round(v)))
    return f"{v:.6g}"


@dataclass(frozen=True)
class RunSettings:
    """The resolved settings of one discharge run, SI (what :func:`tpmsflow.discharge.run_discharge`
    takes), made by :func:`run_settings` from a validated config. Frozen: derive a variant with
    :meth:`replace`. The values are the config's as validated (not converted), so that
    :meth:`as_dict` and the run key hashed from it stay those of the runs already made."""

    L: float                          #: cube edge [m]
    d: float                          #: particle diameter [m]
    density: float                    #: [kg m-3]
    duration: float                   #: simulated time [s]
    sample_interval: float            #: [s]
    dt: float                         #: time step [s]
    threads: int                      #: Numba threads (bookkeeping)
    max_overlap_over_d: float         #: stability-guard overlap limit [1]
    skin_over_d: float                #: Verlet skin [1]
    sleep_speed_over_sqrt_gd: float   #: sleeping particles' speed threshold [1]; 0: off
    sleep_window_t_star: float        #: how long slow before sleeping [1]
    progress_interval: float          #: wall time between progress lines [s] (bookkeeping)
    young: float                      #: [Pa]
    poisson: float                    #: [1]
    restitution: float                #: [1]
    friction: float                   #: [1]
    early_stop: bool
    early_stop_window_t_star: float   #: [1]
    early_stop_ke_ratio: float        #: [1]
    snapshots_t_star: tuple           #: snapshot instants [1]
    overlap_max_over_d: float         #: overlap histogram range [1]
    overlap_bins: int
    force_max_over_weight: float      #: force histogram range [1]
    force_bins: int
    dump_every_samples: int           #: particle dumps every this many samples; 0: none

    #: the fields that only size or watch the job, not part of a run's identity: those of
    #: :data:`BOOKKEEPING_RUN_KEYS` that are fields (set below the class)
    BOOKKEEPING: ClassVar[tuple] = ()

    def replace(self, **changes) -> "RunSettings":
        """A copy with ``changes`` (field names as keywords); an unknown name raises TypeError."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Every field, JSON-ready (the run file's ``settings`` attribute)."""
        out = dataclasses.asdict(self)
        out["snapshots_t_star"] = list(self.snapshots_t_star)
        return out

    def job_params(self) -> dict:
        """:meth:`as_dict` less :attr:`BOOKKEEPING`, keys sorted: a run's identity (the
        workflow's job params and the checkpoint's run key)."""
        d = self.as_dict()
        return {k: d[k] for k in sorted(d) if k not in self.BOOKKEEPING}

    @classmethod
    def from_job_params(cls, job_params: dict, threads: int, progress_interval: float) -> "RunSettings":
        """The settings back from :meth:`job_params` and the job's bookkeeping."""
        d = dict(job_params, threads=threads, progress_interval=progress_interval)
        d["snapshots_t_star"] = tuple(d["snapshots_t_star"])
        return cls(**d)


RunSettings.BOOKKEEPING = tuple(f.name for f in dataclasses.fields(RunSettings)
                                if f.name in BOOKKEEPING_RUN_KEYS)


def run_settings(cfg: dict) -> RunSettings:
    """The resolved, SI settings of one discharge run from a validated config."""
    d = cfg["particle"]["diameter"]
    L = cfg["L_over_d"] * d
    m = cfg["material"]
    return RunSettings(
        L=L,
        d=d,
        density=cfg["particle"]["density"],
        duration=_duration_s(cfg, cfg["run"]["duration"]),
        sample_interval=_duration_s(cfg, cfg["run"]["sample_interval"]),
        dt=cfg["run"]["dt"],
        threads=cfg["run"]["threads"],
        max_overlap_over_d=cfg["run"]["max_overlap_over_d"],
        skin_over_d=cfg["run"]["skin_over_d"],
        sleep_speed_over_sqrt_gd=cfg["run"]["sleep_speed_over_sqrt_gd"],
        sleep_window_t_star=cfg["run"]["sleep_window_t_star"],
        progress_interval=cfg["run"]["progress_interval"],
        young=m["young"],
        poisson=m["poisson"],
        restitution=m["restitution"],
        friction=m["friction"],
        early_stop=bool(cfg["early_stop"]["enabled"]),
        early_stop_window_t_star=cfg["early_stop"]["window_t_star"],
        early_stop_ke_ratio=cfg["early_stop"]["kinetic_energy_ratio"],
        snapshots_t_star=tuple(cfg["snapshots_t_star"]),
        overlap_max_over_d=cfg["histograms"]["overlap_max_over_d"],
        overlap_bins=cfg["histograms"]["overlap_bins"],
        force_max_over_weight=cfg["histograms"]["force_max_over_weight"],
        force_bins=cfg["histograms"]["force_bins"],
        dump_every_samples=cfg["dumps"]["every_samples"],
    )
