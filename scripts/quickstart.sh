#!/usr/bin/env bash
# Quick start (A): set up everything, build, and run the main job on the built-in phantom:
# generate it, convert it into a sparse VDB colon asset, build and store its slab sets and
# centerline (compared with the phantom's ground truth), render one frame from inside the colon
# with the exact reference and with the slab renderer, fly through the colon with the slab
# renderer (300 frames, prints ms/frame and fps), run a short speed-against-error bench (30
# frames, 256^2: tables, CSV, JSON and the speed-vs-error plot in out/bench/), and print the
# asset's statistics.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target vdbslab_cli
out=${VDBSLAB_OUT:-out}
size=${VDBSLAB_PHANTOM_SIZE:-256}
mkdir -p "$out"
vdbslab=build/apps/vdbslab/vdbslab
$vdbslab phantom "$out/phantom.nii.gz" --size "$size"
$vdbslab convert "$out/phantom.nii.gz" "$out/phantom.vdb"
$vdbslab slabs "$out/phantom.vdb" --store --png "$out/slabs.png"
$vdbslab centerline "$out/phantom.vdb" --store --truth "$out/phantom.truth.json" --json "$out/centerline.json"
$vdbslab render "$out/phantom.vdb" -o "$out/frame.png" --res 512x512
$vdbslab render "$out/phantom.vdb" -o "$out/frame-slab.png" --res 512x512 --renderer slab
$vdbslab flythrough "$out/phantom.vdb" -o "$out/flythrough" --frames 300 --res 512x512 --renderer slab --no-write
$vdbslab bench "$out/phantom.vdb" --frames 30 --res 256x256 -o "$out/bench"
$vdbslab info "$out/phantom.vdb"
