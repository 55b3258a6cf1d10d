"""DESIGN.md principle 3: series and profiles are bitwise identical on 1, 2, 3 and 4 ranks."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import channel_case, read_result, run_case


def scenes():
    channel = channel_case(ny=24, nx=6, nz=6, gradient=2.0e5, steps=600)
    wave = channel_case(ny=24, nx=6, nz=6, walls="none", gradient=0.0, steps=600)
    wave["fluid"]["initial"] = {"type": "shear_wave", "amplitude": 2.0e-3, "wavenumber": 2}
    forced_box = channel_case(ny=12, nx=4, nz=12, walls="none", gradient=1.0e5, steps=400)
    for case in (channel, wave, forced_box):
        case["output"].update(series_interval=20, profile_interval=100, profile_bins=12)
    return {"channel": channel, "shear_wave": wave, "forced_box": forced_box}


@pytest.mark.parametrize("scene", ["channel", "shear_wave", "forced_box"])
def test_bitwise_identical_on_1_to_4_ranks(tmp_path, scene):
    case = scenes()[scene]
    results = {}
    for ranks in (1, 2, 3, 4):
        run = run_case(case, tmp_path / f"r{ranks}", ranks=ranks, mpirun=True)
        assert run.returncode == 0, run.stderr
        results[ranks] = read_result(run.result)
        assert results[ranks].attrs["ranks"] == ranks
    reference = results[1]
    assert len(reference.series["step"]) == case["run"]["steps"] // 20
    for ranks, result in results.items():
        assert set(result.series) == set(reference.series)
        for name, values in reference.series.items():
            if name == "wall_time":
                continue
            assert np.array_equal(result.series[name], values), f"{name} differs on {ranks} ranks"
        for name, values in reference.profiles.items():
            assert np.array_equal(result.profiles[name], values), (
                f"profile {name} differs on {ranks} ranks"
            )
    # the flow is not trivial: the comparison means something
    assert np.max(np.abs(reference.profiles["velocity"])) > 0
