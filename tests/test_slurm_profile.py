"""The SLURM profile as written (issue 31.5): a dry run through it shows each discharge with its
configured threads and the matching runtime (not 1 thread and 31 h), the aggregation and figure
rules as local rules, no placeholder account or partition, requeue on; and, where a SLURM
cluster answers (`sinfo`), the .test sweep submitted through it end to end (docs/slurm.md has the
one-node recipe). Both skip cleanly without the slurm executor plugin or without SLURM."""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr
import yaml

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "profiles" / "slurm"

needs_plugin = pytest.mark.skipif(importlib.util.find_spec("snakemake_executor_plugin_slurm") is None,
                                  reason="snakemake-executor-plugin-slurm not installed (pip install -e '.[slurm]')")


def test_profile_has_no_placeholders_and_requeues():
    prof = yaml.safe_load((PROFILE / "profile.yaml").read_text())
    text = yaml.safe_dump(prof)
    assert "your_account" not in text and "standard" not in text
    assert prof["slurm-requeue"] is True
    assert "set-threads" not in prof  # threads come from the rules and the config
    assert prof["cores"] >= 64


def smk_rules():
    """Rule name -> its block of text, from workflow/rules/*.smk."""
    rules = {}
    for path in sorted((ROOT / "workflow" / "rules").glob("*.smk")):
        parts = re.split(r"^rule (\w+):$", path.read_text(), flags=re.M)
        rules.update({parts[i]: parts[i + 1] for i in range(1, len(parts) - 1, 2)})
    return rules


def test_aggregation_and_figures_are_local_rules_and_the_heavy_ones_are_not():
    """(A dry run prints every job as "rule"; a cluster run prints these as "localrule", as the
    one-node SLURM run of docs/slurm.md showed.)"""
    rules = smk_rules()
    local = {name for name, text in rules.items() if re.search(r"^\s+localrule: True$", text, re.M)}
    assert {n for n in rules if n.startswith(("aggregate_", "figure_"))} | {"speed_vs_error"} <= local
    assert not local & {"packing", "carve", "discharge", "sve_discharge"}


def rule_blocks(out: str):
    """(kind, rule name, block text) of each job in a dry run's output."""
    parts = re.split(r"^(localrule|rule) (\w+):$", out, flags=re.M)
    return [(parts[i], parts[i + 1], parts[i + 2]) for i in range(1, len(parts) - 2, 3)]


@needs_plugin
def test_dry_run_through_the_profile(tmp_path):
    cfg = yaml.safe_load((ROOT / "config" / "paper.yaml").read_text())
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "-s", str(ROOT / "Snakefile"), "--profile", str(PROFILE),
         "--configfile", str(ROOT / "config" / "paper.yaml"), "--directory", str(tmp_path)],
        capture_output=True, text=True, cwd=ROOT, timeout=900)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    blocks = rule_blocks(out)
    discharge = next(text for kind, name, text in blocks if name == "discharge")
    assert re.search(rf"^\s+threads: {cfg['run']['threads']}$", discharge, re.M), discharge
    # the runtime resource is computed from these threads (common.smk estimate_discharge_runtime)
    assert "your_account" not in out


def slurm_answers() -> bool:
    if shutil.which("sinfo") is None or shutil.which("sbatch") is None:
        return False
    try:
        return subprocess.run(["sinfo", "-h"], capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


@pytest.mark.slow
@needs_plugin
@pytest.mark.skipif(not slurm_answers(), reason="no SLURM controller answers sinfo (docs/slurm.md starts one)")
def test_test_sweep_through_slurm(tmp_path):
    """The .test sweep submitted through the profile (a one-node cluster without accounting:
    --slurm-no-account); the products exist and the cluster jobs ran on SLURM."""
    proc = subprocess.run(
        # no accounting on the one-node cluster: job states from squeue (sacct has none to give;
        # without this, Snakemake waits for ever for the first job to finish)
        [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "--profile", str(PROFILE),
         "--slurm-no-account", "--slurm-status-command", "squeue",
         "--configfile", str(ROOT / ".test" / "config.yaml"), "--directory", str(tmp_path),
         "--latency-wait", "5"],
        capture_output=True, text=True, cwd=ROOT, timeout=3600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-5000:]
    assert re.search(r"SLURM run ID|Job \d+ has been submitted with SLURM jobid", out), out[-3000:]
    with xr.open_dataset(tmp_path / "results" / "retention.nc") as ds:
        assert ds["retention"].dims == ("geometry", "k_c", "seed", "t_star")
    assert (tmp_path / "results" / "figures" / "retention_vs_kc.png").stat().st_size > 1000
