#!/usr/bin/env bash
# Remakes the seed corpora in tests/fuzz/corpus/ (committed; rerun after a format change):
#   fuzz_nifti / fuzz_meta_nrrd  a 16^3 phantom as .nii, .nii.gz, .mha, .nrrd (first byte picks the
#                                format, see the targets), plus headers declaring absurd sizes
#   fuzz_asset                   a 48^3 phantom asset with stored slab sets and centerline
#   fuzz_text                    that asset's centerline JSON, segment JSON and one slab table
#   fuzz_dicom                   synthetic 16 x 16 CT slices (raw, JPEG 2000, RLE) and one slice
#                                of the shared real series (../shared/data/ct-dicom-j2k, see
#                                ../shared/README.md for its source and licence)
# Usage: tests/fuzz/make-seeds.sh BUILD_DIR (a build with the vdbslab command; fuzz_dicom is used
# from BUILD_DIR when it was built with -DVDBSLAB_FUZZ=ON).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="$(cd "$1" && pwd)"
cli="$build/apps/vdbslab/vdbslab"
corpus="$here/corpus"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
py=/usr/bin/python3

prefixed() { # prefixed <byte> <input> <output>: the target's selector byte, then the file
  { printf "\\x$(printf %02x "$1")"; cat "$2"; } >"$3"
}

mkdir -p "$corpus"/{fuzz_nifti,fuzz_meta_nrrd,fuzz_asset,fuzz_text,fuzz_dicom}
"$cli" -q phantom --size 16 --noise 5 "$tmp/p.nii" >/dev/null
"$cli" -q phantom --size 16 --noise 5 "$tmp/p.nii.gz" >/dev/null
"$cli" -q phantom --size 16 --noise 5 "$tmp/p.mha" >/dev/null
"$cli" -q phantom --size 16 --noise 5 "$tmp/p.nrrd" >/dev/null
prefixed 0 "$tmp/p.nii" "$corpus/fuzz_nifti/phantom16.nii"
prefixed 1 "$tmp/p.nii.gz" "$corpus/fuzz_nifti/phantom16.nii.gz"
prefixed 0 "$tmp/p.mha" "$corpus/fuzz_meta_nrrd/phantom16.mha"
prefixed 1 "$tmp/p.nrrd" "$corpus/fuzz_meta_nrrd/phantom16.nrrd"
# Hand-made edge cases: declared sizes far beyond any budget, zero and negative sizes.
"$py" - "$tmp/p.nii" "$corpus/fuzz_nifti" <<'PY'
import struct, sys
src, out = sys.argv[1], sys.argv[2]
data = bytearray(open(src, 'rb').read())
def variant(name, dims):
    d = bytearray(data)
    struct.pack_into('<8h', d, 40, 3, *dims, 1, 1, 1, 1)  # NIfTI-1 dim[8] at byte 40
    open(f'{out}/{name}.nii', 'wb').write(b'\x00' + d[:400])
variant('huge-dims', (32767, 32767, 32767))
variant('zero-dim', (16, 0, 16))
variant('negative-dim', (16, -16, 16))
PY
printf '\x00ObjectType = Image\nNDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_SHORT\nElementDataFile = LOCAL\n' \
  >"$corpus/fuzz_meta_nrrd/huge-dims.mha"
printf '\x01NRRD0004\ntype: short\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n\n' \
  >"$corpus/fuzz_meta_nrrd/huge-dims.nrrd"

"$cli" -q phantom --size 48 --noise 0 "$tmp/a.nii" >/dev/null
"$cli" -q convert "$tmp/a.nii" "$tmp/a.vdb" >/dev/null
"$cli" -q slabs --store "$tmp/a.vdb" >/dev/null
"$cli" -q centerline --store --step 10 --json "$tmp/centerline.json" "$tmp/a.vdb" >/dev/null
cp "$tmp/a.vdb" "$corpus/fuzz_asset/phantom48.vdb"

prefixed 0 "$tmp/centerline.json" "$corpus/fuzz_text/centerline.json"
"$cli" info --json "$tmp/a.vdb" | "$py" -c 'import json,sys; print(json.dumps(json.load(sys.stdin)["segments"]))' >"$tmp/segments.json"
prefixed 1 "$tmp/segments.json" "$corpus/fuzz_text/segments.json"
"$py" - "$tmp/a.vdb" "$tmp/slabs-z.txt" <<'PY'
import sys, pyopenvdb
grids, meta = pyopenvdb.readAll(sys.argv[1])
open(sys.argv[2], 'w').write(meta['vdbslab_slabs_v1_z'])
PY
prefixed 2 "$tmp/slabs-z.txt" "$corpus/fuzz_text/slabs-z.txt"
printf '\x00{"format":"vdbslab_centerline","version":1,"step_mm":1,"paths":[[]]}' >"$corpus/fuzz_text/empty-path.json"
printf '\x01[{"voxels":-1}]' >"$corpus/fuzz_text/negative-segment.json"

if [ -x "$build/tests/fuzz/fuzz_dicom" ]; then
  VDBSLAB_FUZZ_WRITE_SEEDS="$corpus/fuzz_dicom" "$build/tests/fuzz/fuzz_dicom" >/dev/null 2>&1
fi
real="$here/../../../shared/data/ct-dicom-j2k"
if [ -d "$real" ]; then
  cp "$(ls -d "$real"/* | head -1)" "$corpus/fuzz_dicom/real-j2k-slice.dcm"
  chmod 644 "$corpus/fuzz_dicom/real-j2k-slice.dcm"
fi
du -sh "$corpus"/* >&2
