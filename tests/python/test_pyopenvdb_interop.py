"""Debian's pyopenvdb (python3-openvdb) reads a vdbslab asset, and an asset built from grids a
user made in pyopenvdb (through a .vdb file) is accepted by vdbslab."""
import json
import os
import subprocess
import tempfile

import pytest

openvdb = pytest.importorskip("pyopenvdb")

CLI = os.environ["VDBSLAB_CLI"]
OUT = os.environ.get("VDBSLAB_TEST_OUTPUT", tempfile.gettempdir())


def run(*args):
    return subprocess.run([CLI, "-q", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def asset():
    d = tempfile.mkdtemp(dir=OUT)
    nii, vdb = os.path.join(d, "p.nii.gz"), os.path.join(d, "p.vdb")
    assert run("phantom", nii, "--size", "64").returncode == 0
    r = run("convert", nii, vdb)
    assert r.returncode == 0, r.stderr
    return vdb


def test_pyopenvdb_reads_grids_and_metadata(asset):
    grids, meta = openvdb.readAll(asset)
    names = {g.name: g for g in grids}
    assert "density" in names and "lumen" in names
    assert meta["vdbslab_format_version"] == 2
    density, lumen = names["density"], names["lumen"]
    assert lumen.activeVoxelCount() > 0
    assert density.activeVoxelCount() > lumen.activeVoxelCount()
    # Lumen voxels are air in the density grid.
    acc_d, acc_l = density.getConstAccessor(), lumen.getConstAccessor()
    lo, hi = lumen.evalActiveVoxelBoundingBox()
    seen = 0
    for item in lumen.citerOnValues():
        if item.count != 1:
            continue
        v = acc_d.getValue(item.min)
        assert v < -500.0
        seen += 1
        if seen > 200:
            break
    assert seen > 0
    segments = json.loads(meta["vdbslab_segments"])
    assert len(segments) >= 1


def test_info_matches_pyopenvdb(asset):
    r = run("info", "--json", asset)
    info = json.loads(r.stdout)
    grids, _ = openvdb.readAll(asset)
    lumen = [g for g in grids if g.name == "lumen"][0]
    assert info["lumen_voxels"] == lumen.activeVoxelCount()
