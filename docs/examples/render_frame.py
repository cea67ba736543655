#!/usr/bin/python3
"""Converts a CT volume (or the built-in phantom) into a vdbslab asset, renders one endoluminal
frame with the reference ray caster into numpy and saves it as a PNG.

    PYTHONPATH=build/python_bindings /usr/bin/python3 docs/examples/render_frame.py \
        ../shared/data/ct-dicom-j2k --out frame.png
    PYTHONPATH=build/python_bindings /usr/bin/python3 docs/examples/render_frame.py --phantom

Without an input it uses the shared DICOM series (TotalSegmentator test data, Apache-2.0) when
present, else the phantom. See docs/python.md.
"""
import argparse
import os
import sys
import tempfile

import numpy as np

import vdbslab

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_DICOM = os.path.normpath(os.path.join(HERE, "..", "..", "..", "shared", "data", "ct-dicom-j2k"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input", nargs="?", help="DICOM folder, .nii/.nii.gz, .mha or .nrrd (default: shared DICOM)")
    ap.add_argument("--phantom", action="store_true", help="use the built-in phantom")
    ap.add_argument("--size", type=int, default=96, help="phantom voxels per axis")
    ap.add_argument("--res", default="256x256", help="image WxH")
    ap.add_argument("--out", default="frame.png", help="output image (.png, .exr, ...)")
    ap.add_argument("--work", help="folder for the intermediate files (default: a temporary one)")
    args = ap.parse_args(argv)

    work = args.work or tempfile.mkdtemp(prefix="vdbslab-example-")
    os.makedirs(work, exist_ok=True)
    src = args.input
    if src is None and not args.phantom and os.path.isdir(DEFAULT_DICOM):
        src = DEFAULT_DICOM
    if src is None:
        src = os.path.join(work, "phantom.nii.gz")
        vdbslab.phantom(src, size=args.size)

    # 1. Convert: read -> segment the lumen -> sparse asset. Progress goes to stderr.
    asset_path = os.path.join(work, "asset.vdb")
    stats = vdbslab.convert(src, asset_path,
                            progress=lambda stage, pc: print(f"\r{stage}: {pc:3d} %", end="", file=sys.stderr))
    print(file=sys.stderr)
    print(f"{src} -> {asset_path}: {stats['dims']} voxels, {stats['lumen_voxels']} lumen voxels, "
          f"{len(stats['segments'])} segment(s), {stats['seconds']['total']:.2f} s")

    # 2. Open it, place a camera inside the lumen (the view `vdbslab render` picks by default).
    asset = vdbslab.Asset.open(asset_path)
    view = asset.default_view()
    width, height = (int(v) for v in args.res.lower().split("x"))
    camera = vdbslab.Camera(eye=view["eye"], direction=view["direction"], up=view["up"],
                            fov=70.0, width=width, height=height)

    # 3. Render into numpy: float32 (height, width, 4), premultiplied RGBA, row 0 at the top.
    renderer = vdbslab.ReferenceRenderer(asset, step=0.5, preset="ctc")
    rgba = renderer.render(camera)
    assert rgba.shape == (height, width, 4) and np.isfinite(rgba).all()
    st = renderer.stats
    print(f"rendered {width}x{height} in {st['milliseconds']:.1f} ms, "
          f"{st['samples_per_ray']:.1f} samples/ray, mean alpha {rgba[..., 3].mean():.3f}")

    # 4. Save: the module's OpenImageIO writer (8-bit PNG by extension).
    vdbslab.write_image(args.out, rgba)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
