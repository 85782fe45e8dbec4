"""Discharge bookkeeping, aggregation and figures, on a stand-in engine (fast, no DEM physics).

The stand-in (the ``fake_run`` fixture of tests/conftest.py) honours the engine contract of
docs/interfaces.md: particles leave through the bottom face at a prescribed rate, so retention
curves, crossing times and early stops are known.
"""

from __future__ import annotations

import numpy as np
import pytest

from tpmsflow import aggregate, plotting, variables


def test_run_dataset_bookkeeping(fake_run):
    ds = fake_run()
    ret = ds["retention"].values
    assert ret[0] == 1.0
    assert np.all(np.diff(ret) <= 0)
    n0 = int(ds["n_powder_initial"])
    np.testing.assert_array_equal(ds["n_inside"] + ds["n_evacuated"], n0)
    np.testing.assert_array_equal(ds["exits"].sum("face"), ds["n_evacuated"])
    assert ds["time"].attrs["units"] == "s" and "t_star" in ds.coords
    np.testing.assert_allclose(ds["t_star"][-1], 0.4, rtol=1e-3)
    assert ds.attrs["stop_reason"] == "empty"
    assert ds["arrested"].values[-1] == 1 and ds["arrested"].values[0] == 0
    assert ds["slab_count"].sizes["snapshot"] == 3
    assert int(ds["overlap_hist"].sum()) + int(ds["overlap_overflow"].sum()) == int(ds["n_contacts"].sum())
    for key in ("numba_version", "numpy_version", "git_revision", "package_version", "config", "n_threads",
                "wall_time_s", "particle_steps_per_s"):
        assert key in ds.attrs, key
    assert not variables.missing_metadata(ds)


def test_early_stop_arrested_fills_final_state(fake_run):
    ds = fake_run(k_c_kj=35.0)
    assert ds.attrs["stop_reason"] == "arrested"
    arrested = ds["arrested"].values.astype(bool)
    assert arrested.any()
    final = ds["retention"].values[~arrested][-1]
    np.testing.assert_allclose(ds["retention"].values[arrested], final)
    np.testing.assert_allclose(final, 0.4, atol=0.01)
    assert np.isfinite(float(ds["arrested_t_star"]))


def test_early_stop_off_runs_to_the_end(fake_run, small_config):
    cfg = small_config()
    cfg["early_stop"]["enabled"] = False
    ds = fake_run(k_c_kj=35.0, cfg=cfg)
    assert ds.attrs["stop_reason"] == "completed"
    assert not ds["arrested"].values.any()


def test_crossing_time_interpolates():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    r = np.array([1.0, 0.8, 0.4, 0.0])
    assert aggregate.crossing_time(t, r, 0.5) == pytest.approx(1.75)
    assert aggregate.crossing_time(t, r, 0.1) == pytest.approx(2.75)
    assert np.isnan(aggregate.crossing_time(t, np.ones(4), 0.5))


@pytest.fixture(scope="module")
def run_files(tmp_path_factory, fake_run):
    root = tmp_path_factory.mktemp("runs")
    paths = []
    for g in ("schwarz_p", "gyroid"):
        for k in (0.0, 35.0):
            for s in (1, 2):
                p = root / f"{g}_kc{k:g}_seed{s}.nc"
                fake_run(g, k, s).to_netcdf(p)
                paths.append(p)
    return paths


def test_aggregate_retention(run_files):
    ds = aggregate.aggregate_retention(run_files, geometries=["schwarz_p", "gyroid"])
    assert list(ds["geometry"].values) == ["schwarz_p", "gyroid"]
    assert ds["retention"].dims == ("geometry", "k_c", "seed", "t_star")
    np.testing.assert_allclose(ds["k_c"].values, [0.0, 35e3])
    assert ds["k_c"].attrs["units"] == "J m-3"
    assert "time" in ds.coords and ds["time"].dims == ("t_star",)
    assert ds["final_retention_mean"].dims == ("geometry", "k_c")
    assert np.all(np.isfinite(ds["final_retention_std"]))
    np.testing.assert_allclose(ds["final_retention"].sel(k_c=35e3), 0.4, atol=0.01)
    # k_c = 0 drains fully; retention 0.5 is crossed before retention 0.1
    assert np.all(ds["t50_star"].sel(k_c=0) < ds["t10_star"].sel(k_c=0))
    assert np.all(np.isnan(ds["t10_star"].sel(k_c=35e3)))
    assert not variables.missing_metadata(ds)
    for key in ("Conventions", "title", "source", "history", "references"):
        assert ds.attrs[key]


def test_aggregate_kinematics(run_files):
    ds = aggregate.aggregate_kinematics(run_files)
    assert ds["slab_vz"].dims[:4] == ("geometry", "k_c", "seed", "snapshot")
    assert ds["overlap_hist"].dims == ("geometry", "k_c", "seed", "snapshot", "overlap_bin")
    assert ds["overlap_bin_bounds"].dims == ("overlap_bin", "bounds")
    assert not variables.missing_metadata(ds)


def test_aggregate_refuses_other_time_axis(run_files, tmp_path, fake_run, small_config):
    other = fake_run(cfg=small_config(sample_interval=0.04))
    p = tmp_path / "other.nc"
    other.to_netcdf(p)
    with pytest.raises(ValueError, match="time axis"):
        aggregate.aggregate_retention([run_files[0], p])


def test_figures_render(run_files, tmp_path):
    ret = aggregate.aggregate_retention(run_files)
    kin = aggregate.aggregate_kinematics(run_files)
    figs = [
        plotting.plot_retention_vs_time(ret, "gyroid"),
        plotting.plot_retention_by_geometry(ret, 35e3),
        plotting.plot_retention_vs_kc(ret),
        plotting.plot_kinematics(kin, "schwarz_p", 0.0),
        plotting.plot_contact_histograms(kin, "schwarz_p", 35e3),
    ]
    for i, fig in enumerate(figs):
        assert fig.axes and all(ax.get_xlabel() for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>")
        plotting.save(fig, tmp_path / f"f{i}.png")
        assert (tmp_path / f"f{i}.png").stat().st_size > 1000


def _legend_texts(fig):
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


@pytest.fixture(scope="module")
def holey_files(tmp_path_factory, fake_run):
    """A per-geometry k_c list: Schwarz-P at 0 and 35 kJ m-3, Gyroid at 0 only."""
    root = tmp_path_factory.mktemp("holey")
    paths = []
    for g, k in (("schwarz_p", 0.0), ("schwarz_p", 35.0), ("gyroid", 0.0)):
        p = root / f"{g}_kc{k:g}.nc"
        fake_run(g, k, 1).to_netcdf(p)
        paths.append(p)
    return paths


def test_aggregate_per_geometry_lists_leave_holes(holey_files):
    ds = aggregate.aggregate_retention(holey_files, geometries=["schwarz_p", "gyroid"])
    assert ds.sizes["k_c"] == 2 and ds.sizes["geometry"] == 2
    assert np.all(np.isnan(ds["retention"].sel(geometry="gyroid", k_c=35e3)))
    assert np.isnan(float(ds["final_retention_mean"].sel(geometry="gyroid", k_c=35e3)))
    assert float(ds["final_retention_mean"].sel(geometry="schwarz_p", k_c=35e3)) == pytest.approx(0.4, abs=0.01)
    # the figures draw the cases that were run, and only those
    fig = plotting.plot_retention_vs_time(ds, "gyroid")
    assert [t for t in _legend_texts(fig) if t.startswith("$k_c$")] == [plotting.kc_kj(0.0)]
    fig = plotting.plot_retention_by_geometry(ds, 35e3)
    assert "Gyroid" not in _legend_texts(fig) and "Schwarz-P" in _legend_texts(fig)
    kin = aggregate.aggregate_kinematics(holey_files)
    plotting.plot_kinematics(kin, "schwarz_p", 35e3)


def test_holes_written_and_read_back_are_missing_not_numbers(holey_files, tmp_path):
    """An integer variable of a case not run is NaN after a write and a read (its _FillValue),
    never INT64_MIN or, for ``arrested``, 0 ("not arrested"); the compressed product holds the
    run's values exactly."""
    import xarray as xr

    from tpmsflow import io

    for name, build in (("retention", aggregate.aggregate_retention), ("kinematics", aggregate.aggregate_kinematics)):
        ds = build(holey_files, geometries=["schwarz_p", "gyroid"])
        path = io.write_netcdf(ds, tmp_path / f"{name}.nc", compress=True)
        with xr.open_dataset(path) as back:
            hole = back.sel(geometry="gyroid", k_c=35e3, seed=1)
            ran = back.sel(geometry="schwarz_p", k_c=35e3, seed=1)
            ints = [v for v in ds.data_vars if np.dtype(ds[v].encoding.get("dtype", ds[v].dtype)).kind in "iu"]
            assert ints, name
            for v in ints:
                assert np.all(np.isnan(hole[v].values)), (name, v)
                assert np.all(np.isfinite(ran[v].values)), (name, v)
            for v in ds.data_vars:
                np.testing.assert_array_equal(back[v].values, ds[v].values, err_msg=f"{name}.{v}")
            if name == "retention":
                assert int(ran["n_powder_initial"]) == int(xr.open_dataset(holey_files[1])["n_powder_initial"])
                assert np.any(ran["arrested"].values == 1)  # the fake k_c = 35 run arrests


def test_figures_mark_arrested_runs_and_paper_values_only_at_paper_scale(run_files):
    ds = aggregate.aggregate_retention(run_files)
    # the fake k_c = 35 runs arrest with 40 % inside; the k_c = 0 ones empty the cell (drained)
    assert np.isfinite(plotting._arrest_t_star(ds, geometry="gyroid", k_c=35e3))
    assert np.isnan(plotting._arrest_t_star(ds, geometry="gyroid", k_c=0.0))
    texts = _legend_texts(plotting.plot_retention_vs_kc(ds))
    assert "arrested (early stop)" in texts
    assert not any("paper" in t for t in texts)  # L = 12 d: not the paper's cell
    at_100 = ds.assign_coords(L=100 * float(ds["d"]))
    texts = _legend_texts(plotting.plot_retention_vs_kc(at_100))
    assert "paper's text (L = 100 d)" in texts
    texts = _legend_texts(plotting.plot_retention_vs_time(at_100, "gyroid"))
    assert "paper's text (L = 100 d)" in texts and "early stop (arrested)" in texts
