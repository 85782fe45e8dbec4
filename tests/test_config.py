"""The config schema: complete metadata on every key, defaults, and one rejection per kind of mistake."""

from __future__ import annotations

import copy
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
    leaf = sub.get("items", sub) if sub["type"] == "array" else sub
    if leaf.get("type") in ("number", "integer"):
        assert {"minimum", "exclusiveMinimum"} & set(leaf), f"{key} lacks a lower bound"
        assert {"maximum", "exclusiveMaximum"} & set(leaf), f"{key} lacks an upper bound"
    if leaf.get("type") == "string":
        assert "enum" in leaf, f"{key} is an open string"
    if sub["type"] == "object":
        assert sub.get("additionalProperties") is False, f"{key} accepts unknown keys"


def test_schema_closed_at_top_level():
    assert SCHEMA["additionalProperties"] is False


def test_defaults_are_valid_and_filled():
    cfg = validate({})
    assert cfg["geometries"] and cfg["run"]["dt"] == 1e-6
    assert cfg["particle"]["phi"] == 0.62 and cfg["shell"]["rule"] == "level_set"
    s = run_settings(cfg)
    assert s["duration"] == 0.25 and s["sample_interval"] == 0.005


@pytest.mark.parametrize("path", ["config/config.yaml", "config/paper.yaml", ".test/config.yaml"])
def test_shipped_configs_validate(path):
    cfg = load(ROOT / path)
    assert cfg["geometries"]


def test_paper_config_is_the_full_study():
    cfg = load(ROOT / "config/paper.yaml")
    assert len(cfg["geometries"]) == 6 and len(cfg["k_c"]) == 11
    assert cfg["L_over_d"] == 100
    assert run_settings(cfg)["duration"] == pytest.approx(0.25)


def test_t_star_units_convert():
    cfg = validate({"L_over_d": 100, "run": {"time_unit": "t_star", "duration": 4.0, "sample_interval": 0.1}})
    T = (2 * 100 * 45e-6 / 9.81) ** 0.5
    assert run_settings(cfg)["duration"] == pytest.approx(4 * T)
    assert run_settings(cfg)["sample_interval"] == pytest.approx(0.1 * T)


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
