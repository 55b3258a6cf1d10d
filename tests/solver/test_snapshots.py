"""Snapshots: the fluid fields and the particles in the result file, and the XDMF beside it,
read back through VTK's XDMF reader (the one ParaView uses)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from conftest import channel_case, run_case
from dem_cases import DX, dry_case

xdmf2 = pytest.importorskip("vtkmodules.vtkIOXdmf2")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline  # noqa: E402


def read_xdmf(path):
    """Every time step of an XDMF file: {time: [blocks as dicts of arrays]}."""
    reader = xdmf2.vtkXdmfReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    out = {}
    for t in times:
        reader.UpdateTimeStep(t)
        data = reader.GetOutputDataObject(0)
        blocks = [data.GetBlock(k) for k in range(data.GetNumberOfBlocks())] if data.IsA("vtkMultiBlockDataSet") else [data]
        out[t] = []
        for b in blocks:
            arrays = {b.GetPointData().GetArrayName(k): vtk_to_numpy(b.GetPointData().GetArray(k)) for k in range(b.GetPointData().GetNumberOfArrays())}
            arrays["points"] = vtk_to_numpy(b.GetPoints().GetData()) if hasattr(b, "GetPoints") and b.GetPoints() else None
            arrays["class"] = b.GetClassName()
            out[t].append(arrays)
    return out


@pytest.fixture(scope="module")
def channel(tmp_path_factory):
    case = channel_case(ny=16, nx=4, nz=4, steps=3000)
    case["output"].update(snapshot_interval=1000, profile_interval=1000)
    tmp = tmp_path_factory.mktemp("snap")
    runs = {}
    for ranks in (1, 3):
        run = run_case(case, tmp / f"r{ranks}", ranks=ranks, mpirun=ranks > 1)
        assert run.returncode == 0, run.stderr
        runs[ranks] = run.result
    return runs


def test_fields_agree_with_the_profiles(channel):
    """The velocity field averaged over x and z is the profile (a second path: the profile comes
    from the kernel's row sums, the field from the populations gathered on rank 0)."""
    with h5py.File(channel[1], "r") as f:
        u = f["snapshots/fields/velocity"][...]
        rho = f["snapshots/fields/density"][...]
        steps = f["snapshots/step"][...]
        prof = f["profiles/velocity"][...]
        prof_steps = f["profiles/step"][...]
    assert list(steps) == [0, 1000, 2000, 3000]
    assert u.shape == (4, 4, 16, 4, 3) and rho.shape == (4, 4, 16, 4)
    for s, step in enumerate(steps[1:], start=1):
        row = list(prof_steps).index(step)
        assert np.allclose(u[s, ..., 0].mean(axis=(0, 2)), prof[row], rtol=1e-12, atol=0)
    assert np.max(np.abs(u[0])) < 1e-12 * np.max(u[-1])  # starts at rest (to round-off)
    assert np.max(np.abs(u[-1, ..., 1:])) < 1e-12 * np.max(u[-1, ..., 0])  # flow along x only
    assert np.allclose(rho, 1000.0, rtol=1e-9)


def test_fields_do_not_depend_on_the_rank_count(channel):
    with h5py.File(channel[1], "r") as a, h5py.File(channel[3], "r") as b:
        for name in ("velocity", "density"):
            assert np.array_equal(a["snapshots/fields"][name][...], b["snapshots/fields"][name][...])


def test_xdmf_opens_in_vtk_with_the_fields(channel):
    path = channel[1]
    steps = read_xdmf(path.with_suffix(".xdmf"))
    with h5py.File(path, "r") as f:
        u = f["snapshots/fields/velocity"][...]
        dt = f["lattice"].attrs["dt"]
    assert np.allclose(sorted(steps), [0, 1000 * dt, 2000 * dt, 3000 * dt], rtol=1e-12)
    for s, t in enumerate(sorted(steps)):
        (grid,) = steps[t]
        assert grid["class"] == "vtkImageData"
        assert np.array_equal(grid["velocity"], u[s].reshape(-1, 3))  # x fastest, as VTK orders points


def test_particle_snapshots_open_in_vtk(tmp_path):
    positions = [(2e-6, 3e-6 + 4e-6 * k, 2e-6, 1.0e-6 if k % 2 else 1.4e-6) for k in range(8)]
    case = dry_case(16 * DX, 100 * DX, 16 * DX, walls="smooth", positions=[v for p in positions for v in p], velocities=[0.01, 0, 0] * 8)
    case["run"] = {"steps": 300}
    case["output"] = {"series_interval": 100, "snapshot_interval": 100}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    steps = read_xdmf(run.result.with_suffix(".xdmf"))
    with h5py.File(run.result, "r") as f:
        x = f["snapshots/particles/position"][...]
        radius = f["snapshots/particles/radius"][...]
    assert len(steps) == x.shape[0] == 4
    for s, t in enumerate(sorted(steps)):
        (cloud,) = steps[t]
        assert np.array_equal(cloud["points"], x[s])
        assert np.array_equal(cloud["radius"], radius)
    assert x[-1, 0, 0] > x[0, 0, 0]  # they moved
