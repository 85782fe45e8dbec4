"""Each default is defined once: in :mod:`tpmsflow.params` (physical and run defaults) or beside the
closed sets in :mod:`tpmsflow.tpms` (shell rule and side). The config schema's YAML ``default:``
entries cannot refer to Python, so they are copies: these tests name the key and both values when
a copy differs from its source, and check that the engine's own defaults (``Material()``,
``make_state``, ``Simulation``, ``run_discharge``, the carving and packing functions) are the
constants rather than literals of their own.
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tpmsflow import config as tconfig
from tpmsflow import discharge, packing, params, tpms
from tpmsflow.config import load, load_schema

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = load_schema()

#: schema key -> the constant its default copies (a dotted name under ``tpmsflow``)
SCHEMA_DEFAULTS = {
    "particle.diameter": "params.D_PARTICLE",
    "particle.density": "params.DENSITY",
    "particle.phi": "params.PHI",
    "shell.rule": "tpms.DEFAULT_RULE",
    "shell.thickness_over_d": "params.SHELL_OVER_D",
    "shell.side": "tpms.DEFAULT_SIDE",
    "material.young": "params.YOUNG",
    "material.poisson": "params.POISSON",
    "material.restitution": "params.RESTITUTION",
    "material.friction": "params.FRICTION",
    # run.duration and run.sample_interval are in run.time_unit, whose default is s (checked below)
    "run.duration": "params.RUN_TIME_PAPER",
    "run.sample_interval": "params.SAMPLE_INTERVAL",
    "run.dt": "params.DT",
    "run.max_overlap_over_d": "params.MAX_OVERLAP_OVER_D",
    "run.skin_over_d": "params.SKIN_OVER_D",
    "run.sleep_speed_over_sqrt_gd": "params.SLEEP_SPEED_OVER_SQRT_GD",
    "run.sleep_window_t_star": "params.SLEEP_WINDOW_T_STAR",
    "run.checkpoint_interval": "params.CHECKPOINT_INTERVAL",
    "early_stop.window_t_star": "params.EARLY_STOP_WINDOW_T_STAR",
    "early_stop.kinetic_energy_ratio": "params.EARLY_STOP_KE_RATIO",
    "snapshots_t_star": "params.SNAPSHOT_TSTAR",
    "histograms.overlap_max_over_d": "params.HIST_OVERLAP_MAX_OVER_D",
    "histograms.overlap_bins": "params.HIST_OVERLAP_BINS",
    "histograms.force_max_over_weight": "params.HIST_FORCE_MAX_OVER_WEIGHT",
    "histograms.force_bins": "params.HIST_FORCE_BINS",
}

_MODULES = {"params": params, "tpms": tpms, "packing": packing}


def _constant(name: str):
    module, attr = name.split(".")
    value = getattr(_MODULES[module], attr)
    return list(value) if isinstance(value, tuple) else value


def _schema_entry(key: str) -> dict:
    sub = SCHEMA
    for part in key.split("."):
        sub = sub["properties"][part]
    return sub


def _differs(what: str, found, source: str, expected) -> str:
    return f"{what} = {found!r}, but its source {source} = {expected!r}: edit one place, not a copy"


@pytest.mark.parametrize("key,source", SCHEMA_DEFAULTS.items(), ids=list(SCHEMA_DEFAULTS))
def test_schema_default_is_the_constant(key, source):
    found, expected = _schema_entry(key)["default"], _constant(source)
    assert found == expected, _differs(f"schema default {key}", found, source, expected)


def test_schema_durations_default_to_seconds():
    """run.duration and run.sample_interval copy constants in s: their unit must default to s."""
    assert _schema_entry("run.time_unit")["default"] == "s"


def test_validated_empty_config_is_the_study():
    """What the workflow actually runs with: the defaults filled in by ``validate``."""
    cfg = tconfig.validate({})
    s = tconfig.run_settings(cfg)
    pairs = [("d", s.d, "params.D_PARTICLE"), ("density", s.density, "params.DENSITY"),
             ("young", s.young, "params.YOUNG"), ("poisson", s.poisson, "params.POISSON"),
             ("restitution", s.restitution, "params.RESTITUTION"),
             ("friction", s.friction, "params.FRICTION"), ("dt", s.dt, "params.DT"),
             ("duration", s.duration, "params.RUN_TIME_PAPER"),
             ("sample_interval", s.sample_interval, "params.SAMPLE_INTERVAL"),
             ("early_stop_window_t_star", s.early_stop_window_t_star, "params.EARLY_STOP_WINDOW_T_STAR"),
             ("early_stop_ke_ratio", s.early_stop_ke_ratio, "params.EARLY_STOP_KE_RATIO"),
             ("snapshots_t_star", list(s.snapshots_t_star), "params.SNAPSHOT_TSTAR")]
    for name, found, source in pairs:
        assert found == _constant(source), _differs(f"run_settings(validate({{}}))[{name!r}]", found, source,
                                                    _constant(source))


def test_phi_bounds_are_the_packings():
    """The schema's open interval for particle.phi is the one make_packing accepts."""
    sub = _schema_entry("particle.phi")
    found = (sub["exclusiveMinimum"], sub["exclusiveMaximum"])
    assert found == packing.PHI_RANGE, _differs("schema particle.phi (exclusiveMinimum, exclusiveMaximum)",
                                                found, "packing.PHI_RANGE", packing.PHI_RANGE)


def _enums(schema, path=""):
    if isinstance(schema, dict):
        if "enum" in schema:
            yield path, schema["enum"]
        for k, v in schema.items():
            yield from _enums(v, f"{path}.{k}" if path else k)
    elif isinstance(schema, list):
        for i, v in enumerate(schema):
            yield from _enums(v, f"{path}[{i}]")


@pytest.mark.parametrize("member,source", [("gyroid", "tpms.GEOMETRIES"), ("level_set", "tpms.SHELL_RULES"),
                                           ("negative", "tpms.SIDES")])
def test_schema_closed_sets_are_tpms(member, source):
    """Every schema enum of geometries, shell rules or sides lists exactly tpms' closed set."""
    found = [(path, values) for path, values in _enums(SCHEMA) if member in values]
    assert found, f"no schema enum lists {member!r}"
    for path, values in found:
        assert values == _constant(source), _differs(f"schema enum {path}", values, source, _constant(source))


# --- the engine's and the pipeline's own defaults ---------------------------------------------


def _default(func, name):
    return inspect.signature(func).parameters[name].default


def test_material_defaults_are_params():
    from tpmsflow.dem import Material

    m = Material()
    for field, source in (("young", "params.YOUNG"), ("poisson", "params.POISSON"),
                          ("restitution", "params.RESTITUTION"), ("friction", "params.FRICTION")):
        assert getattr(m, field) == _constant(source), _differs(f"Material().{field}", getattr(m, field), source,
                                                                _constant(source))
    assert m.cohesion == 0.0  # no cohesion unless asked for


def test_engine_signature_defaults_are_params():
    from tpmsflow.dem import Simulation, make_state

    cases = [
        ("make_state(density=)", _default(make_state, "density"), params.DENSITY, "params.DENSITY"),
        ("Simulation(dt=)", _default(Simulation.__init__, "dt"), params.DT, "params.DT"),
        ("Simulation(gravity=)", tuple(_default(Simulation.__init__, "gravity")), (0.0, 0.0, -params.GRAVITY),
         "(0, 0, -params.GRAVITY)"),
        ("Simulation(max_overlap=)", _default(Simulation.__init__, "max_overlap"), params.MAX_OVERLAP_OVER_D,
         "params.MAX_OVERLAP_OVER_D"),
        ("run_discharge(checkpoint_interval=)", _default(discharge.run_discharge, "checkpoint_interval"),
         params.CHECKPOINT_INTERVAL, "params.CHECKPOINT_INTERVAL"),
    ]
    for what, found, expected, source in cases:
        assert found == expected, _differs(what, found, source, expected)


def test_simulation_default_skin_is_params():
    """Without ``skin`` the engine takes params.SKIN_OVER_D of the largest diameter."""
    from tpmsflow.dem import Simulation, make_state

    d = params.D_PARTICLE
    state = make_state(np.array([[0.0, 0.0, 0.0], [3 * d, 0.0, 0.0]]), 0.5 * d)
    sim = Simulation(state, (-10 * d,) * 3, (10 * d,) * 3)
    assert sim.skin == params.SKIN_OVER_D * d, _differs("Simulation(...).skin / d", sim.skin / d,
                                                        "params.SKIN_OVER_D", params.SKIN_OVER_D)


def test_carving_and_packing_defaults():
    cases = []
    for func in (tpms.classify, tpms.volume_fractions, tpms.carve):
        cases.append((f"tpms.{func.__name__}(rule=)", _default(func, "rule"), "tpms.DEFAULT_RULE"))
    for func in (tpms.classify, tpms.carve):
        cases.append((f"tpms.{func.__name__}(side=)", _default(func, "side"), "tpms.DEFAULT_SIDE"))
    for func in (tpms.classify, tpms.volume_fractions, packing.make_packing, packing.n_particles):
        cases.append((f"{func.__module__}.{func.__name__}(d=)", _default(func, "d"), "params.D_PARTICLE"))
    for func in (packing.make_packing, packing.n_particles):
        cases.append((f"{func.__module__}.{func.__name__}(phi=)", _default(func, "phi"), "params.PHI"))
    for what, found, source in cases:
        assert found == _constant(source), _differs(what, found, source, _constant(source))


def test_paper_values_once():
    from tpmsflow import paper

    assert paper.L_OVER_D == params.L_OVER_D_PAPER


def test_paper_config_is_the_papers_parameters():
    """config/paper.yaml is the published study: its cell, run length, sampling and k_c values
    are those of params (a config file, not a default, but the same numbers)."""
    cfg = load(ROOT / "config/paper.yaml")
    assert cfg["run"]["time_unit"] == "s"
    pairs = [("L_over_d", cfg["L_over_d"], "params.L_OVER_D_PAPER"),
             ("run.duration", cfg["run"]["duration"], "params.RUN_TIME_PAPER"),
             ("run.sample_interval", cfg["run"]["sample_interval"], "params.SAMPLE_INTERVAL"),
             ("shell.thickness_over_d", cfg["shell"]["thickness_over_d"], "params.SHELL_OVER_D")]
    for key, found, source in pairs:
        assert found == _constant(source), _differs(f"config/paper.yaml {key}", found, source, _constant(source))
    study = set(params.KC_STUDY)
    for g, k in tconfig.kc_cases(cfg):
        assert params.kc_to_si(k) in study, f"config/paper.yaml k_c {g} {k:g} kJ m-3 is not in params.KC_STUDY"


# --- the k_c unit --------------------------------------------------------------------------------


def test_kc_conversion():
    assert params.KC_PER_KJ == 1e3
    assert params.kc_to_si(35) == 35e3 and params.kc_to_kj(35e3) == 35.0
    for k in params.KC_STUDY:
        assert params.kc_to_si(params.kc_to_kj(k)) == k
    np.testing.assert_array_equal(params.kc_to_kj(np.array(params.KC_STUDY)),
                                  [0, 10, 20, 25, 30, 35, 37, 38, 39, 40, 45])


#: a factor 1e3 (1e3, 1.0e3, 1e+03, ...): in this package, the k_c unit
_FACTOR_1E3 = re.compile(r"(?<![\w.])1(\.0*)?e\+?0*3(?![\w.])", re.I)


def test_kc_converted_only_in_params():
    """No module of the package or the workflow multiplies or divides by 1e3 itself (every such
    factor was a k_c conversion): they call params.kc_to_si / kc_to_kj, the one place the unit
    is converted."""
    files = [p for p in (ROOT / "src" / "tpmsflow").rglob("*.py") if p.name != "params.py"]
    files += list((ROOT / "workflow").rglob("*.smk")) + list((ROOT / "workflow").rglob("*.py"))
    files.append(ROOT / "Snakefile")
    found = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in files
             for i, line in enumerate(p.read_text().splitlines(), 1) if _FACTOR_1E3.search(line)]
    assert not found, ("a factor 1e3 outside tpmsflow.params (a k_c conversion: use params.kc_to_si / "
                       "kc_to_kj; another unit: name its factor in params):\n" + "\n".join(found))


# --- particle kinds ------------------------------------------------------------------------------


class _Stop(Exception):
    pass


class _KindEngine:
    """Catches the kinds make_simulation gives the engine; its own codes are deliberately not the
    cell file's, so a comparison against an engine constant instead of tpms.SHELL shows."""

    FREE, FROZEN = 7, 9

    def make_state(self, position, radius, kind, density):
        self.kind = np.asarray(kind)
        raise _Stop


def test_cell_kinds_mapped_by_the_cell_convention():
    d = params.D_PARTICLE
    L = 10 * d
    kinds = np.array([tpms.SHELL, tpms.POWDER, tpms.POWDER, tpms.SHELL], np.int8)
    cell = xr.Dataset({"position": (("particle", "xyz"), np.zeros((4, 3))),
                       "radius": ("particle", np.full(4, 0.5 * d)), "kind": ("particle", kinds)},
                      attrs={"L": L})
    engine = _KindEngine()
    with pytest.raises(_Stop):
        discharge.make_simulation(cell, tconfig.run_settings(tconfig.validate({"L_over_d": 10})), 0.0,
                                  engine=engine)
    np.testing.assert_array_equal(engine.kind, [9, 7, 7, 9])
