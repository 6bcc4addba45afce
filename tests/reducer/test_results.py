"""The shared result container: schema checks, lossless round trips, CSV export, atomic writes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reducer import results
from reducer.errors import DesignError


def _result(design, n_t=50):
    case = design.case("vp360")
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 0.01, n_t)
    n = design.layout.n_plates
    bearings = ["output"] + [f"n{i + 1}_{side}" for i in range(n) for side in ("input", "support")]
    variables = {
        "crank_angle": case.input_speed_rad_per_s * t,
        "output_angle": -case.input_speed_rad_per_s * t / 63,
        "output_speed": rng.normal(size=n_t),
        "output_acceleration": rng.normal(size=n_t),
        "mesh_force": rng.normal(size=(n_t, n)),
        "mesh_force_vector": rng.normal(size=(n_t, n, 2)),
        "bearing_force": rng.normal(size=(n_t, len(bearings), 2)),
    }
    return results.make_result(
        solver="synthetic", design=design, case=case, case_name="vp360", time=t, variables=variables,
        coords={"bearing": np.array(bearings)},
    )


@pytest.mark.parametrize("suffix", [".nc", ".npz"])
def test_round_trip_is_lossless(design, tmp_path, suffix):
    ds = _result(design)
    path = results.save_result(ds, tmp_path / f"r{suffix}")
    back = results.load_result(path)
    for name in ds.data_vars:
        np.testing.assert_array_equal(back[name].values, ds[name].values)
        assert back[name].attrs["units"] == ds[name].attrs["units"]
    assert list(back["bearing"].values) == list(ds["bearing"].values)
    assert back.attrs["case_input_speed_rad_per_s"] == ds.attrs["case_input_speed_rad_per_s"]
    assert "teeth = 63" in back.attrs["design_toml"]
    assert json.loads(back.attrs["plate_names"]) == ["n1", "n2", "n3"]


def test_schema_refuses_unknown_and_misshaped(design):
    case = design.case("vp360")
    t = np.linspace(0, 1, 5)
    base = {k: t for k in ("crank_angle", "output_angle", "output_speed", "output_acceleration")}
    with pytest.raises(ValueError, match="missing required"):
        results.make_result(solver="x", design=design, case=case, case_name="c", time=t, variables=base)
    bad = {**base, "mesh_force": np.ones((5, 3)), "speed_of_light": t}
    with pytest.raises(ValueError, match="speed_of_light"):
        results.make_result(solver="x", design=design, case=case, case_name="c", time=t, variables=bad)
    bad = {**base, "mesh_force": np.ones((4, 3))}
    with pytest.raises(ValueError, match="mesh_force"):
        results.make_result(solver="x", design=design, case=case, case_name="c", time=t, variables=bad)
    with pytest.raises(ValueError, match="increasing"):
        results.make_result(solver="x", design=design, case=case, case_name="c", time=t[::-1],
                            variables={**base, "mesh_force": np.ones((5, 3))})


def test_netcdf_file_is_the_one_to_netcdf_writes(design, tmp_path):
    """save_result writes through xarray's scipy store (no dask scheduler probe): the bytes of to_netcdf with the
    same engine and format, for a new result and for one read back (its encoding from the file)."""
    ds = _result(design)
    ours = results.save_result(ds, tmp_path / "ours.nc")
    results._clean_attrs(ds).to_netcdf(tmp_path / "xr.nc", engine="scipy", format="NETCDF3_64BIT")
    assert ours.read_bytes() == (tmp_path / "xr.nc").read_bytes()
    back = results.load_result(ours)
    again = results.save_result(back, tmp_path / "again.nc")
    results._clean_attrs(back).to_netcdf(tmp_path / "xr_again.nc", engine="scipy", format="NETCDF3_64BIT")
    assert again.read_bytes() == (tmp_path / "xr_again.nc").read_bytes()


def test_csv_has_one_column_per_series(design, tmp_path):
    ds = _result(design, n_t=7)
    path = results.export_csv(ds, tmp_path / "r.csv")
    header = path.read_text().splitlines()[0]
    assert '"mesh_force[n2] [N]"' in header
    assert '"bearing_force[n3_support,y] [N]"' in header
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (7, 1 + 4 + 3 + 3 * 2 + 7 * 2)
    np.testing.assert_allclose(table[:, 0], ds["time"].values, rtol=1e-9)


def test_failed_write_leaves_nothing(design, tmp_path, monkeypatch):
    ds = _result(design)
    target = tmp_path / "r.nc"

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(type(ds), "dump_to_store", boom)
    with pytest.raises(OSError):
        results.save_result(ds, target)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_suffix_and_missing_file(design, tmp_path):
    with pytest.raises(DesignError, match="suffix"):
        results.save_result(_result(design), tmp_path / "r.txt")
    with pytest.raises(DesignError, match="does not exist"):
        results.load_result(tmp_path / "none.nc")
