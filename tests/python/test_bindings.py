"""Tests of the vdbslab Python module (python_bindings/, issue 7).

Run by the CTest test `python_bindings` (PYTHONPATH=<build>/python_bindings,
VDBSLAB_REQUIRE_BINDINGS=1). The `python_interop` test runs pytest on this whole folder without the
module on the path: there this file is skipped, whereas with VDBSLAB_REQUIRE_BINDINGS=1 a module
that does not import is an error, never a silent skip.
"""
import json
import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

from bindings_import import vdbslab

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE_DIR = os.environ.get("VDBSLAB_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
SHARED = os.environ.get("VDBSLAB_SHARED_DATA", os.path.join(SOURCE_DIR, "..", "shared", "data"))
CLI = os.environ.get("VDBSLAB_CLI", "")


class Progress:
    """A progress callback that records its calls."""

    def __init__(self):
        self.calls = []

    def __call__(self, stage, percent):
        self.calls.append((stage, percent))

    def stages(self):
        return [s for s, _ in self.calls]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("bindings")


@pytest.fixture(scope="module")
def phantom64(work):
    progress = Progress()
    path = str(work / "p64.nii.gz")
    ph = vdbslab.phantom(path, size=64, progress=progress)
    return ph, path, progress


@pytest.fixture(scope="module")
def converted(work, phantom64):
    _, nii, _ = phantom64
    progress = Progress()
    dst = str(work / "p64.vdb")
    stats = vdbslab.convert(nii, dst, progress=progress)
    return stats, dst, progress


@pytest.fixture(scope="module")
def asset(converted):
    return vdbslab.Asset.open(converted[1])


def test_module_is_the_extension():
    assert vdbslab.__file__.endswith(".so"), vdbslab.__file__
    assert vdbslab.version() == vdbslab.__version__
    assert issubclass(vdbslab.InputError, vdbslab.Error)
    assert issubclass(vdbslab.InputError, ValueError)
    assert issubclass(vdbslab.OutputError, OSError)
    assert issubclass(vdbslab.ResourceError, MemoryError)
    assert issubclass(vdbslab.Error, RuntimeError)


def test_phantom_volume_and_truth(phantom64):
    ph, path, _ = phantom64
    hu = ph["hu"]
    assert isinstance(hu, np.ndarray) and hu.dtype == np.float32
    assert hu.shape == (64, 64, 64)
    assert tuple(ph["dims"]) == (64, 64, 64)
    assert np.isfinite(hu).all()
    assert hu.min() < -900 and hu.max() > 300  # air and bone
    assert not hu.flags.owndata  # the C++ buffer, not a copy
    truth = ph["truth"]
    assert truth["dims"] == [64, 64, 64]
    assert len(truth["centerline_world_mm"]) > 10
    assert os.path.isfile(path) and os.path.isfile(ph["truth_path"])
    with open(ph["truth_path"]) as f:
        assert json.load(f)["seed"] == 1
    # In memory only: nothing written.
    small = vdbslab.phantom(size=24, seed=3)
    assert small["path"] is None and small["hu"].shape == (24, 24, 24)


def test_phantom_non_cubic_is_z_y_x():
    ph = vdbslab.phantom(dims=(24, 28, 32), spacing=(2.0, 2.5, 3.0))
    assert ph["hu"].shape == (32, 28, 24)
    assert ph["spacing_mm"] == pytest.approx((2.0, 2.5, 3.0))


def test_rectal_tube_is_cut_off_the_outside_air(tmp_path):
    # The catheter joins the colon's air to the outside air: outside_neck_mm=0 keeps the join
    # (no colon found); the default cuts it off, and the colon keeps at most the tube's inner part.
    ph = vdbslab.phantom(size=192, rectal_tube=True, noise=0.0)
    tube = ph["truth"]["rectal_tube"]
    assert tube["air_voxels"] > 100 and tube["inner_radius_mm"] == pytest.approx(3.5)
    with pytest.raises(vdbslab.EmptyResultError):
        vdbslab.convert_array(ph["hu"], str(tmp_path / "a.vdb"), index_to_world=ph["index_to_world"],
                              outside_neck_mm=0.0)
    assert not (tmp_path / "a.vdb").exists()
    r = vdbslab.convert_array(ph["hu"], str(tmp_path / "b.vdb"), index_to_world=ph["index_to_world"])
    assert len(r["segments"]) == 1 and r["rejected"][0]["role"] == "outside"
    lumen = ph["truth"]["lumen_voxels"]
    assert 0.8 * lumen < r["lumen_voxels"] < lumen + tube["air_voxels"]
    with pytest.raises(ValueError):
        vdbslab.convert_array(ph["hu"], str(tmp_path / "c.vdb"), index_to_world=ph["index_to_world"],
                              outside_neck_mm=-1.0)


def test_progress_callback_is_called(phantom64, converted):
    _, _, p = phantom64
    assert "phantom" in p.stages() and "writing" in p.stages()
    assert all(0 <= pc <= 100 for _, pc in p.calls)
    assert ("phantom", 100) in p.calls
    _, _, c = converted
    for stage in ("reading", "segmenting", "building asset", "writing"):
        assert stage in c.stages(), c.calls


def test_convert_stats_match_info(converted, asset):
    stats, dst, _ = converted
    info = asset.info
    assert info["file"] == dst
    assert info["format_version"] == 2
    assert info["dims"] == [64, 64, 64]
    assert stats["lumen_voxels"] == info["lumen_voxels"] > 0
    assert stats["density_active_voxels"] == info["density_active_voxels"]
    assert stats["file_bytes"] == info["file_bytes"] == os.path.getsize(dst)
    assert len(stats["segments"]) == len(info["segments"]) >= 1
    assert info["parameters"]["air_threshold_hu"] == -800
    assert info["grids"][:2] == ["density", "lumen"]
    assert asset.dims == (64, 64, 64) and asset.shape == (64, 64, 64)


@pytest.mark.skipif(not CLI or not os.path.exists(CLI), reason="vdbslab CLI not built")
def test_info_equals_cli_info_json(converted, asset):
    r = subprocess.run([CLI, "-q", "info", "--json", converted[1]], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == asset.info


def test_lumen_mask(asset):
    mask = asset.lumen_mask()
    info = asset.info
    assert mask.dtype == np.bool_
    assert mask.shape == tuple(reversed(info["dims"]))
    assert int(mask.sum()) == info["lumen_voxels"]


def test_lumen_mask_orientation(work):
    # Non-cubic dims: the mask must be [z, y, x] and lumen voxels must be air in the volume.
    ph = vdbslab.phantom(dims=(56, 60, 64))
    dst = str(work / "aniso.vdb")
    stats = vdbslab.convert_array(ph["hu"], dst, index_to_world=ph["index_to_world"])
    a = vdbslab.Asset.open(dst)
    mask = a.lumen_mask()
    assert mask.shape == (64, 60, 56) == ph["hu"].shape
    assert int(mask.sum()) == stats["lumen_voxels"] == a.info["lumen_voxels"]
    assert (ph["hu"][mask] < -800).all()  # thresholded air, same indexing
    dens = a.density_array()
    assert dens.shape == mask.shape
    assert np.allclose(dens[mask], ph["hu"][mask], atol=1.0)  # half-float density
    assert np.allclose(a.info["index_to_world"], ph["index_to_world"], rtol=1e-12, atol=1e-9)


def test_render_small_frame(asset):
    r = vdbslab.ReferenceRenderer(asset, step=0.5, preset="ctc")
    view = asset.default_view()
    cam = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], fov=70,
                         width=64, height=64)
    img = r.render(cam)
    assert isinstance(img, np.ndarray) and img.dtype == np.float32
    assert img.shape == (64, 64, 4)
    assert np.isfinite(img).all()
    assert not img.flags.owndata  # the C++ image buffer moved into the array
    alpha = img[..., 3]
    assert alpha.max() > 0.5  # inside the colon the wall is hit
    assert (img[..., :3] <= alpha[..., None] + 1e-5).all()  # premultiplied
    st = r.stats
    assert st["rays"] == 64 * 64 and st["samples"] > 0 and st["width"] == 64
    rgba, depth = r.render(cam, depth=True)
    assert depth.shape == (64, 64)
    assert np.array_equal(rgba, img)  # deterministic
    hit = np.isfinite(depth)
    assert hit.any() and (depth[hit] > 0).all()
    # Exhaustive rendering gives the same bits (empty-space skipping is exact).
    ex = vdbslab.ReferenceRenderer(asset, exhaustive=True).render(cam)
    assert np.array_equal(ex, img)
    # So do rays crossing the air alone, without their packet's beam.
    alone = vdbslab.ReferenceRenderer(asset, beams=False)
    assert np.array_equal(alone.render(cam), img)
    assert alone.stats["samples"] == st["samples"]
    # And the baseline build of the march, where the AVX2 one runs by default.
    assert vdbslab.ReferenceRenderer.march_instruction_set() in ("avx2", "baseline")
    assert np.array_equal(vdbslab.ReferenceRenderer(asset, cpu_dispatch=False).render(cam), img)
    # One ray per 2x2 pixels, upsampled: a quarter of the rays, the same frame size, close to it.
    coarse = vdbslab.ReferenceRenderer(asset, pixel_pitch=2)
    low = coarse.render(cam)
    assert low.shape == img.shape and np.isfinite(low).all()
    assert coarse.stats["rays"] == 32 * 32
    assert np.abs(low - img).mean() < 0.05
    with pytest.raises(vdbslab.Error):
        vdbslab.ReferenceRenderer(asset, pixel_pitch=0).render(cam)
    # Adaptive refinement: the pixels it casts are the exact frame's, and it only gets closer.
    fine = vdbslab.ReferenceRenderer(asset, pixel_pitch=2, refine_threshold=4 / 255)
    ref = fine.render(cam)
    assert fine.stats["rays"] > 32 * 32
    changed = np.any(ref != low, axis=2)
    assert changed.any() and np.array_equal(ref[changed], img[changed])
    assert np.abs(ref - img).mean() <= np.abs(low - img).mean()
    with pytest.raises(vdbslab.Error):
        vdbslab.ReferenceRenderer(asset, pixel_pitch=2, refine_threshold=-1).render(cam)


def test_slab_renderer_frame(asset):
    view = asset.default_view()
    cam = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], fov=70,
                         width=64, height=64)
    ref = vdbslab.ReferenceRenderer(asset).render(cam)
    for warp in ("plane", "portal", "mesh", "mipmesh"):
        r = vdbslab.SlabRenderer(asset, warp=warp, compositor="cpu")
        img = r.render(cam)
        assert img.shape == (64, 64, 4) and img.dtype == np.float32
        assert np.isfinite(img).all()
        assert img[..., 3].max() > 0.5
        st = r.stats
        assert st["compositor"] == "cpu" and st["slabs_visible"] >= 1
        again = r.render(cam)
        assert r.stats["slabs_rendered"] == 0  # every slab image reused from the cache
        assert np.array_equal(again, img)
    # Every layer cast exactly: the slab renderer reproduces the reference frame.
    exact = vdbslab.SlabRenderer(asset, exact_layers=1000, compositor="cpu").render(cam)
    assert np.abs(exact - ref).max() < 1e-6
    # ... on a coarse grid, refined: the pixels the refinement casts are the reference's.
    coarse = vdbslab.SlabRenderer(asset, exact_layers=1000, exact_pixel_pitch=2, compositor="cpu").render(cam)
    refined = vdbslab.SlabRenderer(asset, exact_layers=1000, exact_pixel_pitch=2, exact_refine_threshold=4 / 255,
                                   compositor="cpu").render(cam)
    changed = np.any(refined != coarse, axis=2)
    assert changed.any() and np.abs(refined[changed] - ref[changed]).max() < 1e-6
    # Unshaded slab images: pure emission-absorption, still a frame.
    assert np.isfinite(vdbslab.SlabRenderer(asset, shading=False, compositor="cpu").render(cam)).all()
    # Deferred shading (the default): the same coverage (alpha) as the paper's baked lighting, lit
    # per fragment, closer to the reference.
    one_set = dict(compositor="cpu", switch_blend_degrees=0)
    baked = vdbslab.SlabRenderer(asset, deferred_shading=False, hole_fill=0, **one_set).render(cam)
    lit = vdbslab.SlabRenderer(asset, hole_fill=0, **one_set).render(cam)
    assert np.array_equal(lit, vdbslab.SlabRenderer(asset, deferred_shading=True, hole_fill=0, **one_set).render(cam))
    assert np.isfinite(lit).all() and np.array_equal(lit[..., 3], baked[..., 3])
    assert np.abs(lit - ref).mean() < np.abs(baked - ref).mean()
    # Holes cast exactly (by default below 0.5): pixels at or above the opacity keep their values,
    # and the count is told.
    holed = vdbslab.SlabRenderer(asset, **one_set)
    filled = holed.render(cam)
    kept = lit[..., 3] >= 0.5
    assert np.array_equal(filled[kept], lit[kept]) and holed.stats["hole_pixels"] == int((~kept).sum())
    explicit = vdbslab.SlabRenderer(asset, compositor="cpu", deferred_shading=True, hole_fill=0.5,
                                    switch_blend_degrees=10).render(cam)
    assert np.array_equal(vdbslab.SlabRenderer(asset, compositor="cpu").render(cam), explicit)
    with pytest.raises(vdbslab.Error):
        vdbslab.SlabRenderer(asset, hole_fill=2)
    with pytest.raises(vdbslab.Error, match="step"):  # at construction, not at the first render
        vdbslab.SlabRenderer(asset, step=0)
    with pytest.raises(vdbslab.Error, match="step"):
        vdbslab.ReferenceRenderer(asset, step=float("nan"))
    with pytest.raises(vdbslab.Error):
        vdbslab.SlabRenderer(asset, warp="nope")
    with pytest.raises(vdbslab.Error):
        vdbslab.SlabRenderer(asset, exact_refine_threshold=2)
    # The paper's regular mesh grid draws more triangles than the default merged one.
    regular = vdbslab.SlabRenderer(asset, compositor="cpu", mesh_merge=0)
    regular.render(cam)
    merged = vdbslab.SlabRenderer(asset, compositor="cpu")
    merged.render(cam)
    assert regular.stats["triangles"] > merged.stats["triangles"] > 0
    # Set switching knobs reach the renderer (and are checked there).
    assert np.isfinite(vdbslab.SlabRenderer(asset, compositor="cpu", switch_blend_degrees=45).render(cam)).all()
    # A fade takes the default blend's place; a fade and a blend both asked for are refused.
    assert np.isfinite(vdbslab.SlabRenderer(asset, compositor="cpu", switch_fade_frames=3).render(cam)).all()
    for bad in (dict(mesh_merge=-1), dict(switch_blend_degrees=46), dict(switch_fade_frames=-1),
                dict(switch_fade_frames=3, switch_blend_degrees=10)):
        with pytest.raises(vdbslab.Error):
            vdbslab.SlabRenderer(asset, **bad)
    # Prefetch: the images of a frame cast ahead; the frame then finds them all, the same image.
    ahead = vdbslab.SlabRenderer(asset, compositor="cpu")
    turned = vdbslab.Camera(eye=view["eye"], direction=[view["direction"][0] + 0.3, view["direction"][1],
                                                       view["direction"][2]], up=view["up"], fov=70,
                            width=64, height=64)
    assert ahead.prefetch([cam, turned], max_images=100) >= 1
    assert ahead.prefetch([cam, turned]) == 0  # nothing left to cast
    frame = ahead.render(cam)
    assert ahead.stats["host_misses"] == 0 and ahead.stats["prefetch_hits"] >= 1
    assert np.array_equal(frame, vdbslab.SlabRenderer(asset, compositor="cpu").render(cam))


def test_bench_report(asset):
    rep = vdbslab.bench(asset, frames=2, width=24, height=24)
    assert rep["frames"] == 2 and rep["reference_median_ms"] > 0
    names = [c["config"] for c in rep["configs"]]
    assert "reference exhaustive" in names and any("mipmesh" in n for n in names)
    for c in rep["configs"]:
        assert len(c["per_frame"]) == 2 and c["median_ms"] > 0
    exhaustive = next(c for c in rep["configs"] if c["config"] == "reference exhaustive")
    assert exhaustive["psnr_worst_db"] is None  # identical to the reference: infinite PSNR
    assert exhaustive["pop_worst"] == 0 and len(rep["reference_change"]) == 2
    assert exhaustive["pop_ordinary_p99"] == 0 and "pop_switch_local_worst" in exhaustive
    assert rep["preset"] == "ctc"
    swept = vdbslab.bench(asset, frames=2, width=24, height=24, sweep="tolerance", preset="soft-tissue")
    assert [c["config"] for c in swept["configs"]] == [
        "slab mesh, tolerance %d deg" % d for d in (2, 5, 10)]
    assert swept["preset"] == "soft-tissue"
    passes = vdbslab.bench(asset, frames=2, width=24, height=24, sweep="tolerance", preset="soft-tissue",
                           memory_mib=1)  # each slab row in a pass of its own, the same frames
    assert [c["pass"] for c in passes["configs"]] == [0, 1, 2]
    assert len(passes["pass_reference_median_ms"]) == 3
    for a, b in zip(swept["configs"], passes["configs"]):
        assert [f["psnr_db"] for f in a["per_frame"]] == [f["psnr_db"] for f in b["per_frame"]]
    with pytest.raises(vdbslab.Error, match="unknown sweep"):
        vdbslab.bench(asset, frames=2, sweep="warp")
    # Frames the budget cannot hold (the default sweep at 4096^2: 14 GiB) are refused before any work.
    # Frames the budget cannot hold even one row at a time (at 16384^2: 232 bytes a pixel, 58 GiB)
    # are refused before any work.
    with pytest.raises(vdbslab.ResourceError, match="for its frames, one row at a time"):
        vdbslab.bench(asset, frames=2, width=16384, height=16384)
    with pytest.raises(vdbslab.ResourceError, match="memory_budget_gib"):
        vdbslab.bench(asset, frames=2, width=24, height=24, memory_budget_gib=0.01)
    # Frames that do not fit side by side run in passes: 256 MiB for the process, 128 bytes a pixel
    # for the reference's frames and 85 for one slab row's hold one row at a time, not two.
    least = (256 * 2**20 + 64 * 64 * (128 + 85) + 1000) / 2**30
    split = vdbslab.bench(asset, frames=2, width=64, height=64, sweep="tolerance", memory_budget_gib=least)
    assert [c["pass"] for c in split["configs"]] == [0, 1, 2]
    assert split["frame_budget_bytes"] == int(least * 2**30)
    with pytest.raises(ValueError, match="memory_mib"):
        vdbslab.bench(asset, frames=2, memory_mib=-1)


def test_renderers_refuse_frames_over_their_memory_budget(asset):
    """A camera whose frame would need more than memory_budget_gib is refused before any work."""
    view = asset.default_view()

    def camera(n):
        return vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], width=n, height=n)

    # 0.3 GiB (307 MiB) holds 256 MiB for the process, the 64^3 asset's grids and a 512^2 slab
    # frame (67 bytes a pixel: 16.75 MiB), not a 1024^2 one (67 MiB).
    slab = vdbslab.SlabRenderer(asset, compositor="cpu", memory_budget_gib=0.3)
    assert slab.render(camera(512)).shape == (512, 512, 4)
    with pytest.raises(vdbslab.ResourceError, match=r"1024x1024 frame of the slab renderer .*memory_budget_gib"):
        slab.render(camera(1024))
    reference = vdbslab.ReferenceRenderer(asset, memory_budget_gib=0.3)
    assert reference.render(camera(1024)).shape == (1024, 1024, 4)  # 42 bytes a pixel: 42 MiB
    with pytest.raises(vdbslab.ResourceError, match="2048x2048 frame of the reference renderer"):
        reference.render(camera(2048))
    # The default budget (8 GiB) refuses the largest camera at once (65536^2: 168 GiB).
    with pytest.raises(vdbslab.ResourceError, match="65536x65536"):
        vdbslab.ReferenceRenderer(asset).render(camera(65536))
    # Exact layers add a frame of their own (20 bytes a pixel): 86 at 512^2 is 21.5 MiB, still held.
    exact = vdbslab.SlabRenderer(asset, compositor="cpu", exact_layers=1, memory_budget_gib=0.3)
    assert exact.render(camera(512)).shape == (512, 512, 4)
    with pytest.raises(vdbslab.ResourceError, match="86 bytes a pixel"):
        exact.render(camera(1024))
    for bad in (0, -1, float("nan")):
        with pytest.raises(ValueError, match="memory_budget_gib"):
            vdbslab.ReferenceRenderer(asset, memory_budget_gib=bad)
        with pytest.raises(ValueError, match="memory_budget_gib"):
            vdbslab.SlabRenderer(asset, memory_budget_gib=bad)


def test_slab_renderer_tuning_options(asset):
    """The slab renderer's tuning options reach it: the image changes, the budgets act, bad values raise."""
    view = asset.default_view()
    cam = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], width=48, height=48)
    base = vdbslab.SlabRenderer(asset, compositor="cpu", hole_fill=0)
    ref = base.render(cam)
    for kw in ({"mesh_grid": 8}, {"pixel_spacing": 1.0}, {"margin": 0}, {"termination_alpha": 0.5},
               {"warp": "mipmesh", "mipmesh_error_px": 8.0}):
        img = vdbslab.SlabRenderer(asset, compositor="cpu", hole_fill=0, **kw).render(cam)
        assert np.isfinite(img).all() and not np.array_equal(img, ref), kw
    uncached = vdbslab.SlabRenderer(asset, compositor="cpu", host_cache_bytes=0)
    uncached.render(cam)
    uncached.render(cam)
    assert uncached.stats["host_hits"] == 0 and uncached.stats["slabs_rendered"] > 0
    for bad in ({"mesh_grid": 0}, {"pixel_spacing": 0.0}, {"margin": -1}, {"termination_alpha": 2.0},
                {"mipmesh_error_px": 0.0}):
        with pytest.raises(vdbslab.Error):
            vdbslab.SlabRenderer(asset, compositor="cpu", **bad)


def test_compare_images_measures_as_the_bench(asset):
    """compare_images / mean_abs_difference: the library's measures, checked against numpy."""
    view = asset.default_view()
    cam = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], width=48, height=40)
    ref = vdbslab.ReferenceRenderer(asset).render(cam)
    slab = vdbslab.SlabRenderer(asset, compositor="cpu").render(cam)
    e = vdbslab.compare_images(slab, ref)
    d = slab[..., :3].astype(np.float64) - ref[..., :3]
    assert e["psnr_db"] == pytest.approx(10 * np.log10(1 / np.mean(d * d)), abs=1e-9)
    assert e["max_abs"] == pytest.approx(np.abs(d).max(), abs=1e-12)
    assert e["fraction_off_4"] == pytest.approx(np.mean(np.any(np.abs(d) > 4 / 255, axis=2)), abs=1e-12)
    assert -1.0 <= e["ssim"] < 1.0
    same = vdbslab.compare_images(ref, ref[..., :3].copy())  # alpha is not compared
    assert same == {"psnr_db": float("inf"), "ssim": 1.0, "max_abs": 0.0, "fraction_off_4": 0.0}
    assert vdbslab.mean_abs_difference(slab, ref) == pytest.approx(np.abs(d).mean(), rel=1e-9)
    with pytest.raises(vdbslab.Error, match="sizes differ"):
        vdbslab.compare_images(slab[:-1], ref)
    bad = slab.copy()
    bad[2, 3, 0] = np.nan
    with pytest.raises(vdbslab.Error, match="NaN"):
        vdbslab.compare_images(bad, ref)
    with pytest.raises(ValueError, match="rgba must be"):
        vdbslab.compare_images(slab[..., 0], ref)


def test_transfer_functions_of_ones_own(work, asset):
    """preset= takes a name, a .json file or the points; transfer_function() gives a preset's points."""
    ctc = vdbslab.transfer_function("ctc")
    assert ctc["format"] == "vdbslab_transfer_function" and ctc["name"] == "ctc" and len(ctc["points"]) == 6
    view = asset.default_view()
    cam = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"], width=32, height=32)
    by_name = vdbslab.ReferenceRenderer(asset, preset="ctc").render(cam)
    path = work / "mine.json"
    path.write_text(json.dumps(ctc))
    for preset in (str(path), path, ctc, ctc["points"]):
        r = vdbslab.ReferenceRenderer(asset, preset=preset)
        assert np.array_equal(r.render(cam), by_name)
    assert vdbslab.ReferenceRenderer(asset, preset=path).preset == "ctc"
    # A brighter wall of one's own changes the image, in both renderers.
    bright = [[p[0], 1.0, 1.0, 1.0, p[4]] for p in ctc["points"]]
    assert vdbslab.ReferenceRenderer(asset, preset=bright).render(cam)[..., :3].sum() > by_name[..., :3].sum()
    assert np.isfinite(vdbslab.SlabRenderer(asset, preset=bright, compositor="cpu").render(cam)).all()
    assert vdbslab.transfer_function(bright)["name"] == "preset"
    with pytest.raises(vdbslab.InputError, match="in \\[0, 1\\]"):
        vdbslab.ReferenceRenderer(asset, preset=[[0, 1, 1, 1, 2]])
    with pytest.raises(vdbslab.InputError, match="not a preset"):
        vdbslab.ReferenceRenderer(asset, preset="bone")
    with pytest.raises(vdbslab.InputError, match="no such file"):
        vdbslab.SlabRenderer(asset, preset=str(work / "missing.json"))
    with pytest.raises(TypeError):
        vdbslab.ReferenceRenderer(asset, preset=object())


def test_image_files(work):
    """write_image / read_image round trip; NaN and unknown types refused with nothing written."""
    rgba = np.zeros((16, 24, 4), np.float32)
    rgba[..., 0] = np.linspace(0, 1, 24)[None, :]
    rgba[..., 3] = 1.0
    png = os.path.join(work, "img.png")
    vdbslab.write_image(png, rgba)
    back = vdbslab.read_image(png)
    assert back.shape == (16, 24, 4) and np.abs(back - rgba).max() <= 0.5 / 255 + 1e-6
    bad = rgba.copy()
    bad[3, 5, 1] = np.nan
    with pytest.raises(vdbslab.Error, match="NaN"):
        vdbslab.write_image(os.path.join(work, "nan.png"), bad)
    assert not os.path.exists(os.path.join(work, "nan.png"))
    with pytest.raises(vdbslab.Error, match="NaN"):
        vdbslab.write_depth(os.path.join(work, "nan.exr"), np.full((4, 4), np.nan, np.float32))
    assert not os.path.exists(os.path.join(work, "nan.exr"))
    with pytest.raises(vdbslab.OutputError, match="unknown image type"):
        vdbslab.write_image(os.path.join(work, "img.unknownext"), rgba)
    assert not os.path.exists(os.path.join(work, "img.unknownext"))
    assert not [f for f in os.listdir(work) if ".tmp" in f]


def test_camera_in_world_mm():
    cam = vdbslab.Camera(eye=(0, 0, 0), lookat=(0, 10, 0), up=(0, 0, 1), width=32, height=16)
    fwd, right, up = cam.basis()
    assert fwd == pytest.approx((0, 1, 0)) and up == pytest.approx((0, 0, 1))
    ray = cam.ray(16, 8)
    assert ray["direction"] == pytest.approx((0, 1, 0))
    ortho = vdbslab.Camera(eye=(0, 0, 0), direction=(0, 0, -1), up=(0, 0, 1), ortho=True, frame=40,
                           width=64, height=32)
    assert ortho.ortho_height == pytest.approx(20.0)
    assert ortho.up != (0, 0, 1)  # parallel up replaced like the CLI does
    with pytest.raises(vdbslab.Error, match="image size"):
        vdbslab.Camera(eye=(0, 0, 0), lookat=(1, 0, 0), width=0)
    with pytest.raises(ValueError):
        vdbslab.Camera(eye=(0, 0, 0))


def test_slabs(asset):
    lumen = asset.info["lumen_voxels"]
    dims = asset.dims
    for axis in ("x", "y", 2):
        slabs = asset.slabs(axis)
        assert slabs
        # Every lumen voxel belongs to exactly one slab of each set.
        assert sum(s["voxels"] for s in slabs) == lumen
        for s in slabs:
            lo, hi = s["box"]
            assert all(0 <= lo[c] <= hi[c] < dims[c] for c in range(3))
    summary = asset.slab_summary()
    # The default thickness is about 12 mm in voxels of the finest spacing, within [2, 64].
    default = vdbslab.default_slab_thickness(asset.spacing_mm)
    assert default == max(2, min(64, int(vdbslab.DEFAULT_SLAB_THICKNESS_MM / min(asset.spacing_mm) + 0.5)))
    assert vdbslab.default_slab_thickness((0.742, 0.742, 0.742)) == 16
    assert vdbslab.default_slab_thickness((0.6, 0.6, 2.5)) == 20
    with pytest.raises(vdbslab.Error):
        vdbslab.default_slab_thickness((1.0, 0.0, 1.0))
    assert summary["thickness"] == default and len(summary["sets"]) == 3
    assert isinstance(asset.portals("z"), list)
    with pytest.raises(ValueError):
        asset.slabs("w")


def test_centerline(work, converted):
    a = vdbslab.Asset.open(converted[1])
    assert a.centerline is None
    paths = a.compute_centerline(step_mm=2.0)
    assert len(paths) >= 1
    p = paths[0]
    n = len(p["arc_length"])
    assert n > 5
    assert p["position"].shape == (n, 3) and p["direction"].shape == (n, 3)
    assert p["up"].shape == (n, 3) and p["radius"].shape == (n,)
    assert (p["radius"] > 0).all() and (np.diff(p["arc_length"]) > 0).all()
    assert np.allclose(np.linalg.norm(p["direction"], axis=1), 1.0, atol=1e-6)
    saved = str(work / "with-centerline.vdb")
    a.save(saved)
    b = vdbslab.Asset.open(saved)
    again = b.centerline
    assert again is not None and len(again) == len(paths)
    assert np.allclose(again[0]["position"], p["position"], atol=1e-3)
    assert "vdbslab_centerline_v1" in b.info["metadata_keys"]


def test_exceptions_carry_the_file_name(work):
    missing = str(work / "no-such-volume.nii.gz")
    with pytest.raises(vdbslab.InputError) as e:
        vdbslab.convert(missing, str(work / "never.vdb"))
    assert missing in str(e.value)
    assert isinstance(e.value, ValueError)
    assert not os.path.exists(work / "never.vdb")
    with pytest.raises(vdbslab.InputError, match="no-such-asset.vdb"):
        vdbslab.Asset.open(str(work / "no-such-asset.vdb"))
    junk = work / "junk.vdb"
    junk.write_text("not a vdb file")
    with pytest.raises(vdbslab.InputError, match="junk.vdb"):
        vdbslab.Asset.open(str(junk))
    with pytest.raises(vdbslab.OutputError, match="no-such-dir"):
        vdbslab.phantom(str(work / "no-such-dir" / "p.nii.gz"), size=16)
    with pytest.raises(vdbslab.InputError, match="no-such.vdb"):
        vdbslab.convert_grid(str(work / "no-such.vdb"), str(work / "x.vdb"))


def test_dicom_series_choice(work):
    """series= reaches the DICOM reader: a UID start no series has is an InputError that lists them."""
    dicom = os.path.join(SHARED, "ct-dicom-j2k")
    if not os.path.isdir(dicom):
        pytest.skip("shared DICOM series not present")
    assert vdbslab.read_volume(dicom)["dims"] == (512, 512, 20)
    with pytest.raises(vdbslab.InputError, match=r"no series whose SeriesInstanceUID starts with 9\.9.*20 slices"):
        vdbslab.read_volume(dicom, series="9.9")
    with pytest.raises(vdbslab.InputError, match="starts with 9.9"):
        vdbslab.convert(dicom, str(work / "never.vdb"), series="9.9")
    assert not (work / "never.vdb").exists()


def test_empty_and_budget_errors(work):
    tissue = np.full((16, 16, 16), 40.0, dtype=np.float32)
    with pytest.raises(vdbslab.EmptyResultError):
        vdbslab.convert_array(tissue, str(work / "empty.vdb"))
    assert not os.path.exists(work / "empty.vdb")
    with pytest.raises(vdbslab.ResourceError):
        vdbslab.convert_array(tissue, str(work / "budget.vdb"), memory_budget_gib=1e-9)


def test_paths_and_numbers_at_the_boundary(work, converted):
    # bytes and os.PathLike paths name the same file as str (str() of bytes would be "b'...'").
    a = vdbslab.Asset.open(os.fsencode(converted[1]))
    assert a.path == converted[1]
    out = work / "pathlike.nii.gz"
    vdbslab.write_volume(out, np.zeros((4, 4, 4), np.float32))
    assert vdbslab.read_volume(os.fsencode(str(out)))["dims"] == (4, 4, 4)
    # Numbers a plain conversion to integers would make undefined are refused first.
    for bad in (float("nan"), -1.0, 0.0, 1e300):
        with pytest.raises(ValueError, match="memory_budget_gib"):
            vdbslab.read_volume(str(out), memory_budget_gib=bad)
        with pytest.raises(ValueError, match="memory_budget_gib"):
            vdbslab.convert(str(out), str(work / "never.vdb"), memory_budget_gib=bad)
    for dims in ((float("nan"), 32, 32), (1e12, 32, 32), (16.5, 32, 32), (0, 32, 32)):
        with pytest.raises(ValueError, match="dims"):
            vdbslab.phantom(dims=dims)
    with pytest.raises(ValueError, match="thickness"):
        a.slabs("z", thickness=-1)
    with pytest.raises(ValueError, match="thickness"):
        vdbslab.SlabRenderer(a, thickness=-2)
    # A given thickness is the renderer's (and Asset.slabs()'s, which share the sets).
    r = vdbslab.SlabRenderer(a, thickness=3, compositor="cpu")
    assert a.slab_summary(thickness=3)["thickness"] == 3
    assert np.isfinite(r.render(vdbslab.Camera(**a.default_view(), fov=70, width=24, height=24))).all()


def test_callback_exception_stops_the_operation(work):
    class Stop(Exception):
        pass

    def cb(stage, percent):
        if percent > 0:
            raise Stop(stage)

    out = work / "stopped.nii.gz"
    with pytest.raises(Stop):
        vdbslab.phantom(str(out), size=48, progress=cb)
    assert not out.exists()
    with pytest.raises(TypeError):
        vdbslab.phantom(size=8, progress=42)


def test_ctrl_c_interrupts_cleanly(work):
    # SIGINT arrives while C++ runs with the GIL released: the interrupter notices it through
    # PyErr_CheckSignals, the library throws InterruptedError, Python sees KeyboardInterrupt.
    timer = []

    def cb(stage, percent):
        if not timer:
            t = threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT))
            t.start()
            timer.append(t)

    out = work / "interrupted.nii.gz"
    with pytest.raises(KeyboardInterrupt):
        vdbslab.phantom(str(out), size=160, progress=cb)
    timer[0].join()
    assert not out.exists()
    assert not [p for p in os.listdir(work) if "interrupted" in p]
    # The module still works afterwards.
    assert vdbslab.phantom(size=16)["hu"].shape == (16, 16, 16)


def test_pyopenvdb_reads_our_asset(converted, asset):
    openvdb = pytest.importorskip("pyopenvdb")
    grids, meta = openvdb.readAll(converted[1])
    by_name = {g.name: g for g in grids}
    assert by_name["lumen"].activeVoxelCount() == asset.info["lumen_voxels"]
    assert by_name["density"].activeVoxelCount() == asset.info["density_active_voxels"]
    assert meta["vdbslab_format_version"] == 2


def test_asset_from_pyopenvdb_grid(work):
    openvdb = pytest.importorskip("pyopenvdb")
    ph = vdbslab.phantom(size=48, seed=2)
    m = [list(r) for r in ph["index_to_world"]]
    offset = (10, -20, 30)
    grid = openvdb.FloatGrid(background=-1000.0)
    grid.name = "ct"
    # pyopenvdb arrays are indexed [x, y, z]; ours [z, y, x].
    grid.copyFromArray(np.ascontiguousarray(ph["hu"].transpose(2, 1, 0)), ijk=offset, tolerance=0.0)
    # A transform that puts the offset grid where the phantom is: origin moved back by offset.
    m2 = [row[:] for row in m]
    for c in range(3):
        m2[3][c] = m[3][c] - sum(offset[r] * m[r][c] for r in range(3))
    grid.transform = openvdb.createLinearTransform(m2)
    user_vdb = str(work / "user-grid.vdb")
    openvdb.write(user_vdb, grids=[grid])

    dst = str(work / "from-grid.vdb")
    stats = vdbslab.convert_grid(user_vdb, dst, grid="ct")
    ref = vdbslab.convert_array(ph["hu"], str(work / "from-array.vdb"), index_to_world=ph["index_to_world"])
    assert stats["lumen_voxels"] == ref["lumen_voxels"] > 0
    info = vdbslab.Asset.open(dst).info
    assert info["dims"] == [48, 48, 48]
    assert np.allclose(info["index_to_world"], m, atol=1e-9)  # same world positions
    assert info["source"] == user_vdb + ":ct"
    # The asset goes back to pyopenvdb too.
    grids, _ = openvdb.readAll(dst)
    assert {g.name for g in grids} >= {"density", "lumen"}
    with pytest.raises(vdbslab.InputError, match="no grid named 'nope'"):
        vdbslab.convert_grid(user_vdb, str(work / "x.vdb"), grid="nope")


def test_example_script(work):
    script = os.path.join(SOURCE_DIR, "docs", "examples", "render_frame.py")
    png = work / "example.png"
    env = dict(os.environ, PYTHONPATH=os.path.dirname(vdbslab.__file__))
    r = subprocess.run([sys.executable, script, "--phantom", "--size", "48", "--res", "48x32",
                        "--out", str(png), "--work", str(work / "example")],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert vdbslab.read_image(str(png)).shape == (32, 48, 4)


@pytest.mark.skipif(not os.path.isdir(os.path.join(SHARED, "ct-dicom-j2k")), reason="no shared DICOM data")
def test_example_script_on_dicom(work):
    script = os.path.join(SOURCE_DIR, "docs", "examples", "render_frame.py")
    png = work / "dicom.png"
    env = dict(os.environ, PYTHONPATH=os.path.dirname(vdbslab.__file__))
    r = subprocess.run([sys.executable, script, os.path.join(SHARED, "ct-dicom-j2k"), "--res", "32x32",
                        "--out", str(png), "--work", str(work / "dicom")],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
