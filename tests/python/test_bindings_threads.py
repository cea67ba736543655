"""Python threads sharing an Asset or a SlabRenderer while the C++ work runs with the GIL released.

Every call below releases the GIL, so without the bindings' locks these threads would change an
asset's metadata and slab-set cache, or a slab renderer's caches, at the same time (undefined
behaviour: a use-after-free of replaced slab sets, corrupted LRU lists).
"""

import threading

import numpy as np
import pytest

from bindings_import import vdbslab


@pytest.fixture(scope="module")
def asset_path(tmp_path_factory):
    work = tmp_path_factory.mktemp("threads")
    nii, vdb = str(work / "p.nii.gz"), str(work / "p.vdb")
    vdbslab.phantom(nii, size=64)
    vdbslab.convert(nii, vdb)
    return vdb


def run_threads(targets):
    """Runs each callable on its own thread; re-raises the first exception any of them raised."""
    errors = []

    def guarded(f):
        try:
            f()
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            errors.append(e)

    threads = [threading.Thread(target=guarded, args=(f,)) for f in targets]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]


def cameras(asset, n, size=48):
    path = asset.centerline
    if path is None:
        path = asset.compute_centerline(step_mm=2.0, store=False)
    p = path[0]
    picks = np.linspace(0, len(p["arc_length"]) - 1, n).astype(int)
    return [vdbslab.Camera(eye=tuple(p["position"][i]), direction=tuple(p["direction"][i]),
                           up=tuple(p["up"][i]), fov=70, width=size, height=size) for i in picks]


def test_threads_share_an_asset(asset_path):
    a = vdbslab.Asset.open(asset_path)
    lumen = a.info["lumen_voxels"]

    def slabs(thickness):
        def run():
            for _ in range(20):
                # Each call may replace the asset's cached sets with another thickness while the
                # other threads still read theirs.
                for axis in ("x", "y", "z"):
                    assert sum(s["voxels"] for s in a.slabs(axis, thickness=thickness)) == lumen
                assert a.slab_summary(thickness=thickness)["thickness"] == thickness
        return run

    def centerline():
        for _ in range(3):
            a.compute_centerline(step_mm=2.0)  # stores into the metadata
            assert a.centerline is not None
            assert "vdbslab_centerline_v1" in a.metadata
            a.info

    def renderers():
        for t in (3, 5, 0):
            vdbslab.SlabRenderer(a, thickness=t, compositor="cpu")
        a.store_slabs(thickness=4)

    run_threads([slabs(3), slabs(4), slabs(5), centerline, renderers])
    assert a.slab_summary(thickness=4)["thickness"] == 4


def test_threads_share_a_slab_renderer(asset_path):
    a = vdbslab.Asset.open(asset_path)
    cams = cameras(a, 12)
    # The frames one renderer gives on one thread, in this order; a frame depends only on its
    # camera (the default set blend has no history, cached slab images equal fresh ones).
    serial = [vdbslab.SlabRenderer(a, compositor="cpu").render(c) for c in cams]
    shared = vdbslab.SlabRenderer(a, compositor="cpu")
    out = [[None] * len(cams) for _ in range(4)]

    def worker(w):
        def run():
            order = list(range(len(cams)))[w:] + list(range(len(cams)))[:w]
            for i in order:
                out[w][i] = shared.render(cams[i])
                shared.stats
                if i % 5 == w:
                    shared.prefetch(cams[i:i + 3], 4)
                if i == 7 and w == 3:
                    shared.clear_caches()
        return run

    run_threads([worker(w) for w in range(4)])
    for w in range(4):
        for i in range(len(cams)):
            assert np.array_equal(out[w][i], serial[i]), (w, i)


def test_a_gl_slab_renderer_changes_threads(asset_path):
    """A headless GL context is current only during a call: a thread pool's workers may take turns."""
    a = vdbslab.Asset.open(asset_path)
    cams = cameras(a, 4)
    try:
        gl = vdbslab.SlabRenderer(a, compositor="gl")
    except Exception as e:  # noqa: BLE001 - no OpenGL 3.3 context on this machine
        pytest.skip(f"no GL compositor here: {e}")
    alone = [gl.render(c) for c in cams]
    moved = [None] * len(cams)

    def frame(i):
        def run():
            moved[i] = gl.render(cams[i])
        return run

    for i in range(len(cams)):  # one after another, each on a new thread
        run_threads([frame(i)])
    for i in range(len(cams)):
        assert np.array_equal(moved[i], alone[i]), i


def test_threads_share_a_reference_renderer(asset_path):
    a = vdbslab.Asset.open(asset_path)
    sizes = [(32, 32), (40, 24), (24, 48)]
    view = a.default_view()
    r = vdbslab.ReferenceRenderer(a)

    def worker(size):
        def run():
            cam = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], fov=70,
                                 width=size[0], height=size[1])
            for _ in range(5):
                img = r.render(cam)
                assert img.shape == (size[1], size[0], 4)
                st = r.stats  # the last frame's, of some thread: its own figures agree
                assert st["rays"] == st["width"] * st["height"]
        return run

    run_threads([worker(s) for s in sizes])
