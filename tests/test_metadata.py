"""Every variable and coordinate of every product carries units and long_name (one registry)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from tpmsflow import aggregate, variables

GLOBAL_ATTRS = ("Conventions", "title", "source", "history", "references")


@pytest.mark.parametrize("name", sorted(variables.REGISTRY))
def test_registry_entries_complete(name):
    entry = variables.REGISTRY[name]
    assert entry["units"].strip(), name
    assert entry["long_name"].strip(), name


def test_annotate_refuses_unregistered_names():
    ds = xr.Dataset({"mystery": ("x", np.zeros(3))})
    with pytest.raises(KeyError, match="mystery"):
        variables.annotate(ds)


def test_missing_metadata_detects_gaps():
    ds = xr.Dataset({"a": ("x", np.zeros(3), {"units": "m"}), "b": ("x", np.zeros(3), {"units": "1", "long_name": "b"})})
    assert variables.missing_metadata(ds) == ["a"]


def assert_complete(ds: xr.Dataset):
    missing = variables.missing_metadata(ds)
    assert not missing, f"variables without units/long_name: {missing}"
    for key in GLOBAL_ATTRS:
        assert str(ds.attrs.get(key, "")).strip(), f"global attribute {key} missing"


@pytest.fixture(scope="module")
def products(tmp_path_factory, fake_run):
    root = tmp_path_factory.mktemp("products")
    paths = []
    for g in ("schwarz_p", "gyroid"):
        for k in (0.0, 35.0):
            p = root / f"{g}_{k:g}.nc"
            fake_run(g, k).to_netcdf(p)
            paths.append(p)
    ret = root / "retention.nc"
    kin = root / "kinematics.nc"
    aggregate.aggregate_retention(paths).to_netcdf(ret)
    aggregate.aggregate_kinematics(paths).to_netcdf(kin)
    return {"run": paths[0], "retention": ret, "kinematics": kin}


@pytest.mark.parametrize("product", ["run", "retention", "kinematics"])
def test_products_fully_described_after_round_trip(products, product):
    with xr.open_dataset(products[product]) as ds:
        assert_complete(ds)
        if "time" in ds.variables:
            assert ds["time"].dtype.kind == "f" and ds["time"].attrs["units"] == "s"
            assert ds["t_star"].attrs["units"] == "1"
