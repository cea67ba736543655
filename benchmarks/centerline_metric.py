#!/usr/bin/python3
"""Why colon-gca60's atlas mid-line and our centerline part: the atlas line's own construction,
run on our lumen, with the path cost per voxel step (as the atlas) or per millimetre (as ours),
with the colon as scanned and rotated about z.

The Gut Cell Atlas made its mid-lines with Woolz (Comparative-Pathology/GCAModelScripts,
GCAExtractColonPath.py; Woolz's WlzLineSkeletonSegment, Bill Hill 2016): a minimum-cost path over
26-connected voxels in which entering a voxel costs d / (0.1 + b^2), d its distance from the end
the path goes to and b its integer distance from the boundary, whatever the step's length; then a
smoothing cubic B-spline with smoothing factor (2 + n) / 2 in voxel units, n the path's voxel
count. This script does the same on our lumen (air below -800 HU, the component holding the atlas
line's middle point, 1.5 mm voxels; the atlas worked on its own segmentation at a quarter of
0.84 mm, where ours merges loops) between the atlas line's end points, then again with each step
costing its length in voxels. Each row prints the line's mean / median / max distance to the atlas
line, the atlas line's mean distance to it, and its mean wall clearance (Euclidean distance to the
nearest non-lumen voxel centre, at the path's voxels).

With --cli PATH the colon is also converted and given to `vdbslab centerline --truth` at each
rotation (our automatic end points): our own line's figures beside the emulation's, and the
emulation again between our line's end points.

Needs python3-scipy (`apt-get install python3-scipy`); the project does not.

    /usr/bin/python3 benchmarks/centerline_metric.py ../shared/data/colon-gca60 [--rotate 0,30] \
        [--cli build/apps/vdbslab/vdbslab]
"""
import argparse
import gzip
import json
import os
import struct
import subprocess
import sys
import tempfile

import numpy as np

try:
    from scipy import ndimage
    from scipy.interpolate import splev, splprep
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra
except ImportError:
    sys.exit("centerline_metric.py: needs scipy (apt-get install python3-scipy)")

OFFSETS = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
           if (i, j, k) != (0, 0, 0)]


def read_nifti(path):
    """int16 NIfTI-1 with an axis-aligned sform (what colon-gca60.nii.gz is): header bytes, the
    volume [x, y, z], its origin and its (isotropic) spacing."""
    raw = gzip.open(path).read()
    if len(raw) < 352 or struct.unpack("<i", raw[:4])[0] != 348:
        sys.exit(f"{path}: not a NIfTI-1 file")
    nx, ny, nz = struct.unpack("<3h", raw[42:48])
    if struct.unpack("<h", raw[70:72])[0] != 4:
        sys.exit(f"{path}: expected int16 voxels")
    srow = np.array(struct.unpack("<12f", raw[280:328])).reshape(3, 4)
    spacing = srow[0, 0]
    if not np.allclose(srow[:, :3], np.eye(3) * spacing):
        sys.exit(f"{path}: expected an axis-aligned isotropic sform")
    offset = int(struct.unpack("<f", raw[108:112])[0])
    data = np.frombuffer(raw[offset:offset + 2 * nx * ny * nz], dtype="<i2")
    if data.size != nx * ny * nz:
        sys.exit(f"{path}: truncated")
    return bytearray(raw[:352]), data.reshape(nz, ny, nx).transpose(2, 1, 0), srow[:, 3].copy(), spacing


def rotate(volume, origin, spacing, degrees):
    """The volume turned by `degrees` about z around its centre, on a canvas that holds it all;
    returns the new volume, origin and the world map p -> R (p - c) + c."""
    a = np.radians(degrees)
    r = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    shape = np.array(volume.shape)
    centre = origin + spacing * (shape - 1) / 2
    if degrees == 0:
        return volume, origin, lambda p: p
    out_shape = np.array([int(np.ceil(np.hypot(shape[0], shape[1]))) + 4] * 2 + [shape[2]])
    out_origin = centre - spacing * (out_shape - 1) / 2
    offset = (r.T @ (out_origin - centre) + centre - origin) / spacing
    out = ndimage.affine_transform(volume.astype(np.float32), r.T, offset=offset,
                                   output_shape=tuple(out_shape), order=1, cval=float(volume[0, 0, 0]))
    return np.round(out).astype("<i2"), out_origin, lambda p: (np.asarray(p) - centre) @ r.T + centre


def distance_to_polyline(points, line):
    a, b = line[:-1], line[1:]
    ab = b - a
    l2 = np.maximum((ab * ab).sum(1), 1e-12)
    out = np.empty(len(points))
    for i, p in enumerate(points):
        t = np.clip(((p - a) * ab).sum(1) / l2, 0, 1)
        out[i] = np.sqrt((((a + t[:, None] * ab) - p) ** 2).sum(1)).min()
    return out


def woolz_like_lines(lumen, origin, spacing, source_mm, destination_mm):
    """The atlas construction on `lumen` from source to destination (world mm), per step and per
    voxel length. As in Woolz, the search starts at the source and the distance d is taken from
    the destination; the atlas line starts at its destination (the anus), so that is the first
    end point it was given."""
    nodes = np.argwhere(lumen)
    ids = -np.ones(lumen.shape, int)
    ids[tuple(nodes.T)] = np.arange(len(nodes))
    rows, cols, lengths = [], [], []
    for o in OFFSETS:
        q = nodes + o
        ok = ((q >= 0) & (q < lumen.shape)).all(1)
        inside = lumen[tuple(q[ok].T)]
        rows.append(np.arange(len(nodes))[ok][inside])
        cols.append(ids[tuple(q[ok][inside].T)])
        lengths.append(np.full(inside.sum(), np.linalg.norm(o)))
    rows, cols, lengths = np.concatenate(rows), np.concatenate(cols), np.concatenate(lengths)
    n = len(nodes)

    def snap(world):
        return int((((nodes - (np.asarray(world) - origin) / spacing) ** 2).sum(1)).argmin())

    start, end = snap(source_mm), snap(destination_mm)
    # Woolz takes both distances in its octagonal metric, as integers; here the Euclidean distance
    # to the boundary and the 26-neighbour geodesic one to the end, floored: close, not the same.
    edt = ndimage.distance_transform_edt(lumen)
    boundary = np.floor(edt - 1 + 1e-9).clip(0)[tuple(nodes[cols].T)]  # boundary voxels 0
    to_end = np.floor(dijkstra(csr_matrix((lengths, (rows, cols)), shape=(n, n)), indices=end))[cols]
    lines = {}
    for name, step in (("per step (atlas)", 1.0), ("per voxel length", lengths)):
        cost = step * to_end / (0.1 + boundary**2) + 1e-12
        _, parent = dijkstra(csr_matrix((cost, (rows, cols)), shape=(n, n)), indices=start,
                             return_predecessors=True)
        path = [end]
        while path[-1] != start:
            path.append(parent[path[-1]])
        voxels = nodes[path[::-1]]
        tck, _ = splprep(voxels.T.astype(float), s=(2.0 + len(voxels)) / 2.0, k=3)
        line = np.array(splev(np.linspace(0, 1, 4 * len(voxels)), tck)).T * spacing + origin
        lines[name] = (line, spacing * edt[tuple(voxels.T)].mean())
    return lines


def report(lines, truth, ends):
    for name, (line, clearance) in lines.items():
        o = distance_to_polyline(line, truth)
        t = distance_to_polyline(truth, line)
        print(f"  atlas construction{ends}, cost {name:17s}: line -> atlas mean {o.mean():.2f} "
              f"median {np.median(o):.2f} max {o.max():.1f} mm, atlas -> line {t.mean():.2f} mm, "
              f"clearance {clearance:.2f} mm")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="the colon-gca60 folder (colon-gca60.nii.gz, colon-gca60.json)")
    parser.add_argument("--rotate", default="0,30", help="rotations about z, degrees, comma-separated")
    parser.add_argument("--cli", help="the vdbslab executable: also measure our own line")
    args = parser.parse_args()
    for name in ("colon-gca60.nii.gz", "colon-gca60.json"):
        if not os.path.isfile(os.path.join(args.folder, name)):
            sys.exit(f"centerline_metric.py: {os.path.join(args.folder, name)}: no such file")
    header, volume, origin, spacing = read_nifti(os.path.join(args.folder, "colon-gca60.nii.gz"))
    truth_json = json.load(open(os.path.join(args.folder, "colon-gca60.json")))
    truth0 = np.array(truth_json["centerline_world_mm"])
    for degrees in [float(d) for d in args.rotate.split(",")]:
        vol, org, turn = rotate(volume, origin, spacing, degrees)
        truth = turn(truth0)
        air = vol < -800
        labels, _ = ndimage.label(air)
        middle = tuple(np.round((truth[len(truth) // 2] - org) / spacing).astype(int))
        lumen = labels == labels[middle]
        print(f"rotated {degrees:g} deg about z: lumen {int(lumen.sum())} voxels")
        report(woolz_like_lines(lumen, org, spacing, truth[-1], truth[0]), truth, "")
        if args.cli:
            with tempfile.TemporaryDirectory() as tmp:
                nii, vdb, tj, cj = (os.path.join(tmp, f)
                                    for f in ("c.nii.gz", "c.vdb", "t.json", "c.json"))
                h = bytearray(header)
                struct.pack_into("<3h", h, 42, *vol.shape)
                struct.pack_into("<3f", h, 268, *org)
                for r in range(3):
                    struct.pack_into("<f", h, 280 + 16 * r + 12, org[r])
                with gzip.open(nii, "wb") as f:
                    f.write(bytes(h) + np.ascontiguousarray(vol.transpose(2, 1, 0)).tobytes())
                json.dump(dict(truth_json, centerline_world_mm=truth.tolist()), open(tj, "w"))
                subprocess.run([args.cli, "-q", "convert", nii, vdb], check=True,
                               stdout=subprocess.DEVNULL)
                out = subprocess.run([args.cli, "centerline", vdb, "--truth", tj, "--json", cj],
                                     check=True, capture_output=True, text=True).stdout
                print("  vdbslab centerline (automatic ends): " +
                      "; ".join(l.strip() for l in out.splitlines() if "->" in l))
                ours = np.array(json.load(open(cj))["paths"][0]["position_mm"])
            # The atlas construction between our automatic ends (the farthest pair, trimmed to the
            # last inscribed sphere), in the direction the atlas runs: from the caecal end.
            report(woolz_like_lines(lumen, org, spacing, ours[-1], ours[0]), truth, ", our ends")


if __name__ == "__main__":
    main()
