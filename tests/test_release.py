"""The data release's generated tables (tpmsflow.release) and the paper's stated values (tpmsflow.paper)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import xarray as xr

from tpmsflow import paper, params, release
from tpmsflow.config import validate

D = params.D_PARTICLE


def _run_file(path, geometry, k_c_kj, final, stop_reason, L_over_d=100, n0=500_000):
    t = np.linspace(0.0, 8.25, 51)
    ret = np.maximum(final, 1.0 - t / 3.0)  # 0.5 at t* = 1.5, 0.1 at t* = 2.7 when final < 0.1
    L = L_over_d * D
    vz = np.full((6, 10), np.nan)
    vz[:, :3] = -0.5 * params.velocity_scale(L)  # peak |v_z| / sqrt(2 g L) = 0.5
    ds = xr.Dataset(
        {"retention": ("time", ret), "max_overlap_over_d": ("time", np.linspace(0.001, 0.012, 51)),
         "slab_vz": (("snapshot", "slab"), vz), "n_powder_initial": ((), n0),
         "arrested_t_star": ((), 3.0 if stop_reason != "completed" else np.nan),
         "overlap_hist": (("snapshot", "overlap_bin"), np.array([[5, 2, 0, 0]] * 5 + [[5, 2, 1, 0]])),
         "overlap_overflow": ("snapshot", np.zeros(6, int)),
         "overlap_bin_bounds": (("overlap_bin", "bounds"), np.array([[0, 1], [1, 2], [2, 3], [3, 4]]) * 0.005)},
        coords={"t_star": ("time", t), "geometry": ((), geometry), "k_c": ((), k_c_kj * 1e3), "seed": ((), 1),
                "L": ((), L), "d": ((), D)},
        attrs={"stop_reason": stop_reason, "wall_time_s": 3723.0, "particle_steps_per_s": 7.1e6, "n_threads": 1,
               "cpu": "AMD EPYC (2 cores)", "git_revision": "abc123", "resumed_from_checkpoint": 0},
    )
    ds.to_netcdf(path)
    return path


def test_run_row_reads_the_numbers(tmp_path):
    row = release.run_row(_run_file(tmp_path / "a.nc", "schwarz_p", 0, 0.003, "arrested"))
    assert row["n0"] == 500_000 and row["final"] == pytest.approx(0.003)
    assert row["t50"] == pytest.approx(1.5) and row["t10"] == pytest.approx(2.7)
    assert row["status"] == "arrested at t* = 3.00" and row["arrested"]
    assert row["max_overlap"] == pytest.approx(0.012)
    assert row["snapshot_max_overlap"] == pytest.approx(0.015)  # the upper edge of the highest occupied bin
    assert row["peak_speed"] == pytest.approx(0.5)
    table = release.runs_table([row])
    assert "| Schwarz-P | 0 | 1 | 500000 | 0.30 | 1.500 | 2.700 | arrested at t* = 3.00 |" in table
    assert "1:02:03" in table and "7.1e+06" in table and "abc123" in table


def test_paper_table_verdicts(tmp_path):
    rows = [release.run_row(_run_file(tmp_path / f"{g}{k}.nc", g, k, f, "arrested"))
            for g, k, f in (("schwarz_p", 0, 0.0032), ("gyroid", 0, 0.03), ("schwarz_p", 39, 0.95),
                            ("schwarz_p", 35, 0.5))]
    table = release.paper_table(rows)
    lines = {ln.split(" | ")[0]: ln for ln in table.splitlines()}
    assert "agrees (+0.01 pp)" in lines["| final retention, Schwarz-P, k_c = 0"]
    assert "differs (+2.21 pp)" in lines["| final retention, Gyroid, k_c = 0"]
    assert lines["| final retention above 90 %, Schwarz-P, k_c = 39"].endswith("| agrees |")
    assert "differs" in lines["| final retention, Schwarz-P, k_c = 35"]
    assert lines["| final retention below 1 %, Gyroid, k_c = 0"].endswith("| differs |")
    order = [ln for ln in table.splitlines() if "order of final retention at k_c = 0" in ln][0]
    assert order.endswith("| agrees |")
    # every row has the header's four cells: a '|' inside a cell (|v_z|) is escaped
    for ln in table.splitlines():
        assert len(re.findall(r"(?<!\\)\|", ln)) == 5, ln
    assert any(r"\|v_z\|" in ln for ln in table.splitlines())


def test_missing_list_and_blocks(tmp_path):
    cfg = validate({"geometries": ["schwarz_p", "gyroid"], "k_c": {"schwarz_p": [0, 35], "gyroid": [0]},
                    "L_over_d": 100, "seeds": [1]})
    rows = [release.run_row(_run_file(tmp_path / "a.nc", "schwarz_p", 0, 0.003, "arrested"))]
    text = release.missing_list(cfg, rows)
    assert text.startswith("1 of 3 runs are here") and "Schwarz-P 35 (seed 1), Gyroid 0 (seed 1)" in text
    doc = "head\n<!-- BEGIN runs -->\nold\n<!-- END runs -->\ntail\n"
    assert release.replace_block(doc, "runs", "new") == "head\n<!-- BEGIN runs -->\nnew\n<!-- END runs -->\ntail\n"
    empty = "a\n<!-- BEGIN runs -->\n<!-- END runs -->\nb\n"
    once = release.replace_block(empty, "runs", "row 1\nrow 2")
    assert once == "a\n<!-- BEGIN runs -->\nrow 1\nrow 2\n<!-- END runs -->\nb\n"
    assert release.replace_block(once, "runs", "new") == "a\n<!-- BEGIN runs -->\nnew\n<!-- END runs -->\nb\n"
    with pytest.raises(ValueError, match="BEGIN paper"):
        release.replace_block(doc, "paper", "x")


def test_paper_values_as_the_text_states_them():
    assert paper.stated_final("schwarz_p", 0) == ("=", 0.0031)
    assert paper.stated_final("gyroid", 35.0) == ("=", 0.222)
    assert paper.stated_final("diamond", 35) == (">", 0.5)
    assert paper.stated_final("schwarz_p", 39) == (">", 0.9)
    assert paper.stated_final("gyroid", 37) is None
    # the text's ordering at k_c = 0 is the order of its stated values
    vals = [paper.FINAL_RETENTION[(g, 0)] for g in paper.ORDER[0]]
    assert vals == sorted(vals)


def test_onset_of_rapid_discharge():
    t = np.linspace(0.0, 6.0, 61)
    r = np.where(t < 3.0, 1.0 - 0.01 * t, np.maximum(0.97 - 0.5 * (t - 3.0), 0.05))
    assert release.onset_t_star(t, r) == pytest.approx(3.0)
    assert np.isnan(release.onset_t_star(t, np.ones_like(t)))
