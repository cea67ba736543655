#!/usr/bin/env bash
# Quick start (B): set up everything, build, and run all tests (CTest: GoogleTest + pytest), then
# the ASan + UBSan build over every unit and CLI test with short fuzz runs (scripts/sanitize.sh
# address). VDBSLAB_SANITIZERS=all adds the TSan build of the concurrency tests (about 7 more
# minutes on 2 cores; kept out of the default to keep CI well under 45 minutes), =none skips both.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
jobs=$(nproc)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DVDBSLAB_BUILD_TESTS=ON -DVDBSLAB_BUILD_BENCHMARKS=ON \
  -DVDBSLAB_BUILD_PYTHON=ON -DPython_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs" --timeout 900
sanitizers=${VDBSLAB_SANITIZERS:-address}
if [ "$sanitizers" != none ]; then
  ./scripts/sanitize.sh "$sanitizers"
fi
