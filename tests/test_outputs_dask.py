"""netCDF outputs written from inside a Dask worker (as the study runner's workers write their cache)."""
import numpy as np
import pytest
import xarray as xr

from dem.outputs import write_netcdf

distributed = pytest.importorskip("distributed")


def test_write_netcdf_inside_a_dask_worker(tmp_path):
    # xarray asks the active scheduler for a write lock; inside a worker that is the distributed
    # scheduler, which cannot name a lock after an in-memory buffer
    ds = xr.Dataset({"tau": ("record", np.linspace(0.0, 1.0, 5), {"units": "Pa", "long_name": "shear stress"})})
    path = tmp_path / "run.nc"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            client.submit(write_netcdf, ds, path).result()
    with xr.open_dataset(path, engine="h5netcdf") as again:
        np.testing.assert_array_equal(again["tau"].values, ds["tau"].values)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]
