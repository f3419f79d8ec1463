"""Result files (heavyhaul.results): atomic, the umask's permissions, exact CSV, no
stale temporary files."""

import os
import stat

import numpy as np
import pytest
import xarray as xr

from heavyhaul.results import load, save


def _run():
    t = np.linspace(0.0, 1.0, 11)
    x = 0.1 + np.arange(11) * (1 / 3) + 1e-17 * np.arange(11)  # digits beyond 10
    return xr.Dataset({"X1": ("t", x, {"units": "m"})}, coords={"t": ("t", t, {"units": "s"})},
                      attrs=dict(preset="paper"))


@pytest.mark.parametrize("suffix", [".nc", ".csv"])
@pytest.mark.parametrize("mask,mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_results_get_the_umasks_permissions(tmp_path, suffix, mask, mode):
    old = os.umask(mask)
    try:
        path = save(_run(), tmp_path / f"r{suffix}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode


def test_csv_numbers_read_back_exactly(tmp_path):
    ds = _run()
    path = save(ds, tmp_path / "r.csv")
    body = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    table = np.loadtxt(body[1:], delimiter=",")
    assert table[:, 1].tobytes() == ds["X1"].values.tobytes()
    assert table[:, 0].tobytes() == ds["t"].values.tobytes()


def test_a_write_killed_midway_leaves_nothing_the_next_write_keeps(tmp_path):
    # kill -9 during a write leaves .r.nc.<pid>.part; the next write of r.nc removes it,
    # but not one whose writer still runs (pid 1 here)
    dead = tmp_path / ".r.nc.4194303.part"
    live = tmp_path / ".r.nc.1.part"
    other = tmp_path / ".q.nc.4194303.part"
    for f in (dead, live, other):
        f.write_text("half")
    save(_run(), tmp_path / "r.nc")
    assert not dead.exists() and live.exists() and other.exists()
    assert load(tmp_path / "r.nc")["X1"].values.tobytes() == _run()["X1"].values.tobytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([".q.nc.4194303.part",
                                                                 ".r.nc.1.part", "r.nc"])
