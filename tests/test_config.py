"""The config schema: complete metadata on every key, defaults, and one rejection per kind of mistake."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tpmsflow import config as tconfig
from tpmsflow.config import ConfigError, load, load_schema, run_settings, validate

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = load_schema()


def _walk(schema, path=""):
    for key, sub in schema.get("properties", {}).items():
        yield f"{path}{key}", sub
        if sub.get("type") == "object":
            yield from _walk(sub, f"{path}{key}.")


@pytest.mark.parametrize("key,sub", list(_walk(SCHEMA)), ids=[k for k, _ in _walk(SCHEMA)])
def test_every_key_documented_and_bounded(key, sub):
    for field in ("description", "unit", "default", "type"):
        assert field in sub, f"{key} lacks {field}"
    types = sub["type"] if isinstance(sub["type"], list) else [sub["type"]]
    leaves = [sub] if types[0] not in ("array", "object") else []
    if "array" in types:
        leaves.append(sub["items"])
    if "object" in types and isinstance(sub.get("additionalProperties"), dict):
        # a mapping of closed keys (propertyNames) to arrays, e.g. k_c per geometry
        assert "enum" in sub["propertyNames"], f"{key} accepts any key"
        leaves.append(sub["additionalProperties"]["items"])
    elif "object" in types:
        assert sub.get("additionalProperties") is False, f"{key} accepts unknown keys"
    for leaf in leaves:
        if leaf.get("type") in ("number", "integer"):
            assert {"minimum", "exclusiveMinimum"} & set(leaf), f"{key} lacks a lower bound"
            assert {"maximum", "exclusiveMaximum"} & set(leaf), f"{key} lacks an upper bound"
        if leaf.get("type") == "string":
            # a closed set, or a path whose characters are constrained
            assert "enum" in leaf or "pattern" in leaf, f"{key} is an open string"


def test_schema_closed_at_top_level():
    assert SCHEMA["additionalProperties"] is False


def test_defaults_are_valid_and_filled():
    cfg = validate({})
    assert cfg["geometries"] and cfg["run"]["dt"] == 1e-6
    assert cfg["particle"]["phi"] == 0.62 and cfg["shell"]["rule"] == "level_set"
    s = run_settings(cfg)
    assert s.duration == 0.25 and s.sample_interval == 0.005


@pytest.mark.parametrize("path", ["config/config.yaml", "config/paper.yaml", ".test/config.yaml"])
def test_shipped_configs_validate(path):
    cfg = load(ROOT / path)
    assert cfg["geometries"]


def test_paper_config_is_the_full_study():
    """The paper's 27 runs exactly: its k_c per geometry, L = 100 d, seed 1, 0.25 s."""
    cfg = load(ROOT / "config/paper.yaml")
    cases = tconfig.kc_cases(cfg)
    assert len(cases) == 27
    by_geometry = {g: [k for gg, k in cases if gg == g] for g in cfg["geometries"]}
    assert by_geometry["schwarz_p"] == [0, 10, 20, 25, 35, 37, 38, 39, 40, 45]
    assert by_geometry["gyroid"] == [0, 20, 25, 30, 35, 37, 38, 39, 45]
    for g in ("diamond", "iwp", "frd", "i2y"):
        assert by_geometry[g] == [0, 35]
    assert cfg["L_over_d"] == 100 and cfg["seeds"] == [1]
    # and three packing seeds where the transition is chaotic
    runs = tconfig.run_cases(cfg)
    assert len(runs) == 27 + 8
    extra = sorted((g, k) for g, k, s in runs if s != 1)
    assert extra == sorted([(g, k) for g, k in (("schwarz_p", 38), ("schwarz_p", 39), ("gyroid", 35), ("gyroid", 39))] * 2)
    assert run_settings(cfg).duration == pytest.approx(0.25)
    assert run_settings(cfg).sample_interval == pytest.approx(0.005)


def test_kc_per_geometry():
    cfg = validate({"geometries": ["schwarz_p", "gyroid"], "k_c": {"gyroid": [35, 0], "schwarz_p": [38]},
                    "figures": {"detail_k_c": [38]}})
    # geometries in config order, each geometry's k_c in its own list's order
    assert tconfig.kc_cases(cfg) == [("schwarz_p", 38.0), ("gyroid", 35.0), ("gyroid", 0.0)]
    assert tconfig.kc_values(cfg) == [0.0, 35.0, 38.0]
    one = validate({"geometries": ["schwarz_p", "gyroid"], "k_c": [0, 35]})
    assert tconfig.kc_cases(one) == [("schwarz_p", 0.0), ("schwarz_p", 35.0), ("gyroid", 0.0), ("gyroid", 35.0)]


@pytest.mark.parametrize("k_c,needle", [
    ({"schwarz_p": [0]}, "no list for geometry 'gyroid'"),
    ({"schwarz_p": [0], "gyroid": [0], "diamond": [0]}, "'k_c.diamond': geometry 'diamond' is not in geometries"),
    ({"schwarz_p": [0, 300], "gyroid": [0]}, "'k_c.schwarz_p[1]'"),
    ({"schwarz_p": [], "gyroid": [0]}, "'k_c.schwarz_p'"),
    ({"schwarz_p": [0], "cube": [0]}, "'k_c'"),
    ({"schwarz_p": [1, 1.0000000001], "gyroid": [0]}, "'k_c.schwarz_p': values"),
    ({"schwarz_p": [0], "gyroid": "35"}, "'k_c.gyroid'"),
])
def test_kc_per_geometry_rejected(k_c, needle):
    with pytest.raises(ConfigError, match=None) as err:
        validate({"geometries": ["schwarz_p", "gyroid"], "k_c": k_c})
    assert needle in str(err.value), str(err.value)


def test_detail_kc_must_be_in_some_list():
    with pytest.raises(ConfigError, match="figures.detail_k_c"):
        validate({"geometries": ["schwarz_p", "gyroid"], "k_c": {"schwarz_p": [0], "gyroid": [35]},
                  "figures": {"detail_k_c": [20]}})


def test_t_star_units_convert():
    cfg = validate({"L_over_d": 100, "run": {"time_unit": "t_star", "duration": 4.0, "sample_interval": 0.1}})
    T = (2 * 100 * 45e-6 / 9.81) ** 0.5
    assert run_settings(cfg).duration == pytest.approx(4 * T)
    assert run_settings(cfg).sample_interval == pytest.approx(0.1 * T)


BAD = {
    "unknown top-level key": ({"geometrys": ["gyroid"]}, "geometrys"),
    "unknown nested key": ({"run": {"dtt": 1e-6}}, "run.dtt"),
    "wrong type (number as string)": ({"L_over_d": "forty"}, "L_over_d"),
    "wrong type (float seed)": ({"seeds": [1.5]}, "seeds[0]"),
    "wrong type (object as list)": ({"run": [1, 2]}, "run"),
    "wrong type (boolean)": ({"early_stop": {"enabled": "yes"}}, "early_stop.enabled"),
    "below minimum": ({"k_c": [0, -5]}, "k_c[1]"),
    "above maximum": ({"run": {"dt": 1.0}}, "run.dt"),
    "exclusive bound": ({"particle": {"phi": 0.64}}, "particle.phi"),
    "not in enum": ({"geometries": ["cube"]}, "geometries[0]"),
    "enum (shell rule)": ({"shell": {"rule": "thick"}}, "shell.rule"),
    "empty list": ({"k_c": []}, "k_c"),
    "duplicate values": ({"seeds": [1, 1]}, "seeds"),
    "cross-key: sampling longer than the run": ({"run": {"duration": 0.01, "sample_interval": 0.02}}, "run.sample_interval"),
    "cross-key: snapshot after the end": ({"run": {"duration": 0.01}}, "snapshots_t_star"),
    "cross-key: figure k_c not swept": ({"k_c": [0], "figures": {"detail_k_c": [35]}}, "figures.detail_k_c[0]"),
    "cross-key: shell thicker than the cell": ({"L_over_d": 8, "shell": {"thickness_over_d": 4}}, "shell.thickness_over_d"),
    # NaN passes every JSON-Schema bound (issue 31: accepted before)
    "NaN (dt)": ({"run": {"dt": float("nan")}}, "run.dt"),
    "NaN (phi)": ({"particle": {"phi": float("nan")}}, "particle.phi"),
    "NaN in a list (k_c)": ({"k_c": [0, float("nan")]}, "k_c[1]"),
    "NaN (L_over_d)": ({"L_over_d": float("nan")}, "L_over_d"),
}


@pytest.mark.parametrize("bad,key", list(BAD.values()), ids=list(BAD))
def test_rejects_with_key_named(bad, key):
    with pytest.raises(ConfigError) as err:
        validate(copy.deepcopy(bad))
    assert repr(key) in str(err.value) or key in str(err.value), str(err.value)


def test_kc_label():
    assert tconfig.kc_label(35) == "35"
    assert tconfig.kc_label(35.0) == "35"
    assert tconfig.kc_label(37.5) == "37.5"


def test_snakemake_refuses_bad_config_before_any_job(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"run": {"dt": -1}}))
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", str(bad), "-d", str(tmp_path / "wd"),
         "-s", str(ROOT / "Snakefile")],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )
    assert proc.returncode != 0
    assert "run.dt" in proc.stdout + proc.stderr
    assert not (tmp_path / "wd" / "results").exists()


def test_replicates_add_seeds_to_chosen_cases():
    cfg = validate({"geometries": ["schwarz_p", "gyroid"], "k_c": [0, 35], "seeds": [1],
                    "replicates": {"seeds": [2, 3], "k_c": {"gyroid": [35]}}})
    assert tconfig.run_cases(cfg) == [("schwarz_p", 0.0, 1), ("schwarz_p", 35.0, 1), ("gyroid", 0.0, 1),
                                      ("gyroid", 35.0, 1), ("gyroid", 35.0, 2), ("gyroid", 35.0, 3)]
    assert tconfig.run_cases(validate({"k_c": [0], "seeds": [4, 5]})) == [("schwarz_p", 0.0, 4), ("schwarz_p", 0.0, 5),
                                                                        ("gyroid", 0.0, 4), ("gyroid", 0.0, 5)]


@pytest.mark.parametrize("rep,needle", [
    ({"seeds": [2], "k_c": {"gyroid": [20]}}, "'replicates.k_c.gyroid[0]': (gyroid, 20 kJ m-3) is not a case"),
    ({"seeds": [1], "k_c": {"gyroid": [35]}}, "'replicates.seeds[0]': seed 1 is already in seeds"),
    ({"seeds": [], "k_c": {"gyroid": [35]}}, "'replicates.seeds'"),
    ({"seeds": [2], "k_c": {"cube": [35]}}, "'replicates.k_c'"),
])
def test_replicates_rejected(rep, needle):
    with pytest.raises(ConfigError) as err:
        validate({"geometries": ["schwarz_p", "gyroid"], "k_c": [0, 35], "seeds": [1], "replicates": rep})
    assert needle in str(err.value), str(err.value)


def test_run_settings_are_frozen_and_round_trip_through_the_job_params():
    """The settings are one typed, frozen object: a variant is made with ``replace`` (an unknown
    name is refused), the job's params leave out only the bookkeeping, and the job rebuilds the
    same settings from them."""
    import dataclasses

    s = run_settings(load(ROOT / "config/paper.yaml"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.dt = 2e-6
    with pytest.raises(TypeError):
        s.replace(time_step=2e-6)
    t = s.replace(dt=2e-6)
    assert t.dt == 2e-6 and s.dt == 1e-6
    job = s.job_params()
    assert list(job) == sorted(job)
    assert set(job) == {f.name for f in dataclasses.fields(s)} - {"threads", "progress_interval"}
    assert s.L == pytest.approx(100 * 45e-6) and job["snapshots_t_star"] == list(s.snapshots_t_star)
    back = type(s).from_job_params(job, threads=s.threads, progress_interval=s.progress_interval)
    assert back == s
    assert json.loads(json.dumps(s.as_dict())) == s.as_dict()
