"""The Snakemake workflow end to end on the tiny .test config, in a scratch working directory.

Checks: dry run and lint clean; the whole chain runs and its NetCDF products say what they should;
a rerun does nothing; deleting one run re-runs only it (and what is downstream of it); changing one
k_c touches only its jobs; a killed discharge job leaves no file that looks complete.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml

from tpmsflow import variables

ROOT = Path(__file__).resolve().parents[1]
TEST_CONFIG = ROOT / ".test" / "config.yaml"


def snakemake(*args, workdir=None, configfile=TEST_CONFIG, timeout=900, check=True):
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "--cores", "2"]
    if configfile is not None:
        cmd += ["--configfile", str(configfile)]
    if workdir is not None:
        cmd += ["--directory", str(workdir)]
    proc = subprocess.run(cmd + list(args), capture_output=True, text=True, cwd=ROOT, timeout=timeout)
    proc.out = proc.stdout + proc.stderr  # Snakemake reports on stderr
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def job_counts(dry_run_output: str) -> dict[str, int]:
    """Rule -> job count from the 'Job stats' table of a dry run."""
    counts = {}
    block = dry_run_output.split("Job stats:", 1)
    if len(block) < 2:
        return counts
    for line in block[1].splitlines()[3:]:
        m = re.match(r"^(\w+)\s+(\d+)\s*$", line)
        if not m:
            break
        counts[m.group(1)] = int(m.group(2))
    counts.pop("total", None)
    return counts


def test_dry_run_default_config(tmp_path):
    proc = snakemake("-n", workdir=tmp_path, configfile=ROOT / "config" / "config.yaml")
    counts = job_counts(proc.out)
    assert counts["discharge"] >= 4 and counts["figure_retention_vs_kc"] == 1


def test_dry_run_paper_config(tmp_path):
    proc = snakemake("-n", workdir=tmp_path, configfile=ROOT / "config" / "paper.yaml")
    counts = job_counts(proc.out)
    # the 27 runs of the paper and 8 replicates (2 more seeds at 4 chaotic cases)
    assert counts["discharge"] == 35 and counts["carve"] == 10 and counts["packing"] == 3


def test_lint_clean():
    proc = snakemake("--lint", configfile=None)
    assert "Congratulations, your workflow is in a good condition" in proc.out


def test_snakefmt_clean():
    snakefmt = shutil.which("snakefmt")
    if snakefmt is None:
        pytest.skip("snakefmt not installed (pip install -e '.[test]')")
    proc = subprocess.run([snakefmt, "--check", "Snakefile", "workflow/rules"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """The .test sweep, run once in a scratch directory."""
    wd = tmp_path_factory.mktemp("sweep")
    t0 = time.perf_counter()
    snakemake(workdir=wd)
    print(f".test sweep: {time.perf_counter() - t0:.1f} s")
    return wd


def test_sweep_products(sweep):
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    with xr.open_dataset(sweep / "results" / "retention.nc") as ret:
        assert ret["retention"].dims == ("geometry", "k_c", "seed", "t_star")
        assert list(ret["geometry"].values) == cfg["geometries"]
        np.testing.assert_allclose(ret["k_c"].values, np.array(cfg["k_c"]) * 1e3)
        assert ret["k_c"].attrs["units"] == "J m-3"
        assert ret["time"].attrs["units"] == "s" and ret["t_star"].attrs["units"] == "1"
        r = ret["retention"].values
        np.testing.assert_array_equal(r[..., 0], 1.0)
        assert np.all(np.diff(r, axis=-1) <= 0), "retention increased"
        assert np.all((r >= 0) & (r <= 1))
        for name in ("final_retention", "t50_star", "t10_star"):
            assert f"{name}_mean" in ret and f"{name}_std" in ret
        assert not variables.missing_metadata(ret)
        for key in ("Conventions", "title", "source", "history", "references"):
            assert ret.attrs[key]
    with xr.open_dataset(sweep / "results" / "kinematics.nc") as kin:
        assert kin.sizes["snapshot"] == len(cfg["snapshots_t_star"])
        assert kin["slab_vz"].attrs["units"] == "m s-1"
        assert int(kin["n_contacts"].min()) > 0
        assert not variables.missing_metadata(kin)


def test_run_files_conserve_mass(sweep):
    runs = sorted((sweep / "results" / "runs").glob("*.nc"))
    assert len(runs) == 4
    for p in runs:
        with xr.open_dataset(p) as ds:
            n0 = int(ds["n_powder_initial"])
            assert n0 > 0
            np.testing.assert_array_equal(ds["n_inside"] + ds["n_evacuated"], n0)
            np.testing.assert_array_equal(ds["exits"].sum("face"), ds["n_evacuated"])
            np.testing.assert_allclose(ds["retention"], ds["n_inside"] / n0)
            for key in ("config", "numba_version", "numpy_version", "git_revision", "n_threads", "wall_time_s",
                        "particle_steps_per_s"):
                assert key in ds.attrs, key
            assert not variables.missing_metadata(ds)


def test_figures_exist(sweep):
    figs = sweep / "results" / "figures"
    names = {p.name for p in figs.iterdir()}
    for stem in ("retention_vs_time_schwarz_p", "retention_vs_time_gyroid", "retention_by_geometry_kc0",
                 "retention_by_geometry_kc35", "retention_vs_kc", "kinematics_gyroid_kc35",
                 "contact_histograms_schwarz_p_kc0"):
        for ext in ("png", "pdf"):
            assert f"{stem}.{ext}" in names
            assert (figs / f"{stem}.{ext}").stat().st_size > 1000


def test_logs_and_benchmarks(sweep):
    log = next((sweep / "logs" / "discharge").glob("*.log")).read_text()
    assert "retention" in log and "particle-steps/s" in log and "ETA" in log
    assert list((sweep / "benchmarks" / "discharge").glob("*.tsv"))


def test_rerun_does_nothing(sweep):
    proc = snakemake("-n", workdir=sweep)
    assert "Nothing to be done" in proc.out


def test_changing_one_kc_touches_only_its_jobs(sweep, tmp_path):
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["k_c"] = [0, 30]
    changed = tmp_path / "changed.yaml"
    changed.write_text(yaml.safe_dump(cfg))
    counts = job_counts(snakemake("-n", workdir=sweep, configfile=changed).out)
    assert counts["discharge"] == len(cfg["geometries"])
    assert "packing" not in counts and "carve" not in counts


def test_threads_change_reruns_nothing(sweep, tmp_path):
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["run"]["threads"] = 2
    changed = tmp_path / "threads.yaml"
    changed.write_text(yaml.safe_dump(cfg))
    out = snakemake("-n", workdir=sweep, configfile=changed).out
    assert "Nothing to be done" in out, out


def test_bookkeeping_change_reruns_nothing(sweep, tmp_path):
    """Wall-clock bookkeeping (how often a run checkpoints and logs, the throughput assumed for its
    runtime) changes no result: no job re-runs (issue 31.3; every discharge re-ran before)."""
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["run"].update(checkpoint_interval=1234.0, progress_interval=17.0, expected_particle_steps_per_s=5.0e5)
    changed = tmp_path / "bookkeeping.yaml"
    changed.write_text(yaml.safe_dump(cfg))
    out = snakemake("-n", workdir=sweep, configfile=changed).out
    assert "Nothing to be done" in out, out
    # still recorded in each run file, as the job used them (not among its params)
    with xr.open_dataset(next((sweep / "results" / "runs").glob("*.nc"))) as ds:
        recorded = yaml.safe_load(ds.attrs["config"])
    assert {"threads", "checkpoint_interval", "progress_interval"} <= set(recorded)
    assert not {"checkpoint_interval", "progress_interval"} & set(recorded["run"])


def test_deleted_and_damaged_runs_rebuild_alone(sweep):
    """Deleting one run re-runs only it (and what is downstream of it); a truncated one is named,
    moved to <name>.corrupt and rebuilt by the same invocation (issue 31.4; before, every rerun
    failed on a raw netCDF error until the file was found and deleted by hand). Both in one
    invocation, so that the figures are re-made once."""
    deleted = sweep / "results" / "runs" / "gyroid_kc35_L12_seed1.nc"
    deleted.unlink()
    damaged = sweep / "results" / "runs" / "schwarz_p_kc0_L12_seed1.nc"
    damaged.write_bytes(damaged.read_bytes()[:4000])
    dry = snakemake("-n", workdir=sweep)
    assert "schwarz_p_kc0_L12_seed1.nc cannot be read" in dry.out and "moved to" in dry.out, dry.out
    assert (damaged.parent / (damaged.name + ".corrupt")).exists()
    counts = job_counts(dry.out)
    assert counts["discharge"] == 2
    assert "packing" not in counts and "carve" not in counts
    assert counts["aggregate_retention"] == 1 and counts["aggregate_kinematics"] == 1
    snakemake(workdir=sweep)
    for path in (deleted, damaged):
        with xr.open_dataset(path) as ds:
            assert ds["retention"].values[0] == 1.0
    assert "Nothing to be done" in snakemake("-n", workdir=sweep).out


def start_until_progress(cfg_file, wd, target, timeout):
    """Start Snakemake on ``target`` in its own process group and return (process, discharge log)
    once the discharge has logged two progress lines; fail if it ends first or never reports."""
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "--cores", "1", "--configfile",
           str(cfg_file), "--directory", str(wd), target]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    log = wd / "logs" / "discharge" / (Path(target).stem + ".log")
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if log.exists() and log.read_text().count("t* =") >= 2:
                return proc, log
            if proc.poll() is not None:
                pytest.fail("snakemake finished before it could be interrupted")
            time.sleep(0.5)
        pytest.fail("discharge never reported progress")
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise


def test_ctrl_c_checkpoints_and_the_resumed_log_appends(tmp_path):
    """Ctrl-C (SIGINT to Snakemake's process group) writes the discharge's checkpoint; the next
    invocation resumes from it and its log lines follow the interrupted attempt's (issue 31.6)."""
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["geometries"] = ["schwarz_p"]
    cfg["k_c"] = [0]
    cfg["run"].update(duration=1.5, progress_interval=0.1, checkpoint_interval=3600)
    cfg["early_stop"] = {"enabled": False}
    cfg_file = tmp_path / "long.yaml"
    cfg_file.write_text(yaml.safe_dump(cfg))
    wd = tmp_path / "wd"
    target = "results/runs/schwarz_p_kc0_L12_seed1.nc"
    proc, log = start_until_progress(cfg_file, wd, target, timeout=1800)
    try:
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    first = log.read_text()
    assert "SIGINT received: checkpoint written" in first, first
    assert (wd / "results" / "checkpoints" / "schwarz_p_kc0_L12_seed1.npz").exists()
    assert not (wd / target).exists()
    snakemake(target, workdir=wd, configfile=cfg_file, timeout=1800)
    text = log.read_text()
    assert text.startswith(first), "the resumed job's log replaced the interrupted one's"
    assert "resumed from checkpoint" in text[len(first):]
    with xr.open_dataset(wd / target) as ds:
        assert ds.attrs["resumed_from_checkpoint"] == 1


def test_killed_discharge_leaves_nothing_complete(tmp_path):
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["geometries"] = ["schwarz_p"]
    cfg["k_c"] = [0]
    cfg["run"].update(duration=3.0, progress_interval=0.1)  # killed after 0.2 t*, well before the end
    long_cfg = tmp_path / "long.yaml"
    long_cfg.write_text(yaml.safe_dump(cfg))
    wd = tmp_path / "wd"
    target = "results/runs/schwarz_p_kc0_L12_seed1.nc"
    proc, log = start_until_progress(long_cfg, wd, target, timeout=600)
    os.killpg(proc.pid, signal.SIGKILL)  # snakemake and its job, nothing gets to clean up
    proc.wait()
    assert "done:" not in log.read_text(), "the run finished before it was killed"
    runs = wd / "results" / "runs"
    visible = [p.name for p in runs.iterdir() if not p.name.startswith(".")] if runs.exists() else []
    assert visible == [], f"a killed job left {visible}"
    # the next invocation (after removing the dead process's lock) runs the job again and completes it
    snakemake("--unlock", workdir=wd, configfile=long_cfg)
    snakemake(target, workdir=wd, configfile=long_cfg, timeout=900)
    with xr.open_dataset(wd / target) as ds:
        assert ds["retention"].values[0] == 1.0


def test_speed_vs_error_target(sweep):
    """`snakemake speed_vs_error` on the .test grid: the study's products, one row per (knob,
    value), the early-stop settings cut from the conservative run, and the base's own runs shared."""
    snakemake("speed_vs_error", workdir=sweep)
    res = sweep / "results"
    for name in ("speed_vs_error.nc", "speed_vs_error.md", "speed_vs_error.png", "speed_vs_error.pdf"):
        assert (res / name).stat().st_size > 0, name
    runs = sorted(p.relative_to(res / "speed_vs_error" / "runs").as_posix()
                  for p in (res / "speed_vs_error" / "runs").glob("*/*.nc"))
    assert runs == ["dt2us/schwarz_p_kc0_seed1.nc", "dt2us/schwarz_p_kc0_seed2.nc",
                    "early_stop_ref/schwarz_p_kc0_seed1.nc", "early_stop_ref/schwarz_p_kc0_seed2.nc"]
    with xr.open_dataset(res / "speed_vs_error.nc") as ds:
        assert not variables.missing_metadata(ds)
        assert sorted(ds["setting"].values) == ["base", "dt2us", "early_stop_ref", "window0.1"]
        assert ds.sizes["row"] == 9  # dt: 2, window: 2, L, skin, ke, shell, sleep: 1 each
        # the conservative run's own criterion is the base's (0.5 t*, 0.01): the base is that run
        np.testing.assert_array_equal(ds["retention"].sel(setting="base"),
                                      ds["retention"].sel(setting="early_stop_ref"))
        ref_rows = ds["is_reference"].values == 1
        assert np.all(ds["l2_distance_error"].values[ref_rows] == 0.0)
        assert np.all(ds["wall_time"].values > 0) and np.all(ds["particle_steps"].values > 0)
        assert ds["t50_star_noise"].attrs["units"] == "1"
    text = (res / "speed_vs_error.md").read_text()
    assert "| dt | 2 µs |  |" in text and "| dt | 1 µs | RD |" in text  # 1 us: finest and default
    assert "Nothing to be done" in snakemake("-n", "speed_vs_error", workdir=sweep).out


def test_data_release_on_a_clone(sweep, tmp_path):
    """A clone holds the committed runs, aggregates and figures but no packings, cells or
    Snakemake metadata: with rebuild_intermediates false nothing is re-run; a missing run is
    made (with its packing and cell, on demand); the aggregates and figures are re-made from the
    runs that exist without any discharge (aggregate_existing_runs)."""
    clone = tmp_path / "clone"
    for sub in ("runs", "figures"):
        shutil.copytree(sweep / "results" / sub, clone / "results" / sub)
    for name in ("retention.nc", "kinematics.nc"):
        shutil.copy2(sweep / "results" / name, clone / "results" / name)
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["rebuild_intermediates"] = False
    release_cfg = tmp_path / "release.yaml"
    release_cfg.write_text(yaml.safe_dump(cfg))
    assert "Nothing to be done" in snakemake("-n", workdir=clone, configfile=release_cfg).out
    (clone / "results" / "runs" / "gyroid_kc35_L12_seed1.nc").unlink()
    counts = job_counts(snakemake("-n", workdir=clone, configfile=release_cfg).out)
    assert counts["discharge"] == 1 and counts["carve"] == 1 and counts["packing"] == 1
    out = snakemake("-n", "products", "figures", "--forcerun", "aggregate_retention", "aggregate_kinematics",
                    "--config", "aggregate_existing_runs=True", workdir=clone, configfile=release_cfg).out
    counts = job_counts(out)
    assert "discharge" not in counts and "packing" not in counts and "carve" not in counts
    assert counts["aggregate_retention"] == 1 and counts["figure_retention_vs_kc"] == 1
    # the gyroid k_c = 35 figures are not asked for: that case has no run
    assert "kinematics_gyroid_kc35" not in out and "kinematics_gyroid_kc0" in out


def test_data_release_never_reruns_a_committed_run(sweep, tmp_path):
    """On the machine that made the runs (Snakemake's metadata present, recording each run's
    cell as its input), switching to release mode (rebuild_intermediates false) leaves every run
    file standing: no input-set, parameter, code or mtime trigger re-runs it, a forced run of the
    rule leaves it alone, and deleting one run makes exactly that run again."""
    made = tmp_path / "made"
    shutil.copytree(sweep, made, ignore=shutil.ignore_patterns("speed_vs_error"))
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    cfg["rebuild_intermediates"] = False
    cfg.setdefault("early_stop", {})["window_t_star"] = 0.25  # a discharge parameter changed
    release_cfg = tmp_path / "release.yaml"
    release_cfg.write_text(yaml.safe_dump(cfg))
    (made / "results" / "packings" / "L12_seed1.nc").touch()  # a newer packing upstream
    out = snakemake("-n", "runs", workdir=made, configfile=release_cfg).out
    assert "Nothing to be done" in out, out
    out = snakemake("-n", "runs", "--forcerun", "discharge", workdir=made, configfile=release_cfg).out
    assert "discharge" not in job_counts(out), out
    (made / "results" / "runs" / "schwarz_p_kc0_L12_seed1.nc").unlink()
    out = snakemake("-n", "runs", workdir=made, configfile=release_cfg).out
    assert job_counts(out).get("discharge") == 1 and "schwarz_p_kc0_L12_seed1.nc" in out, out
