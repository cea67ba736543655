#!/usr/bin/env bash
# Quick start (B): set up everything, build, and run all tests (CTest: GoogleTest + pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
jobs=$(nproc)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DVDBSLAB_BUILD_TESTS=ON -DVDBSLAB_BUILD_BENCHMARKS=ON \
  -DVDBSLAB_BUILD_PYTHON=ON -DPython_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs" --timeout 900
