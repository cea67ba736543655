#!/usr/bin/env bash
# Sanitizer builds and runs (docs/reliability.md). Part of the README test command (.ci/run).
#   address  clang, ASan + UBSan, in build-asan: the library, the command and every unit and CLI
#            test, then a short, fixed-seed run of each libFuzzer target (tests/fuzz/CMakeLists.txt)
#   thread   clang, TSan, in build-tsan: the concurrency tests (tests/unit/test_Concurrency.cpp)
#   all      both (default)
# Any sanitizer report fails the run: reports go to files under <build>/sanitizer-reports/ as well
# as failing the process, so a CLI test that expects a non-zero exit cannot hide one.
# The sanitizer builds compile as unity builds (batches of 8 sources): about half the build time,
# which is what keeps them in CI.
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:-all}
jobs=$(nproc)
root=$PWD

configure() { # configure <build dir> <sanitizer> [cmake args...]
  local dir=$1 san=$2
  shift 2
  cmake -S . -B "$dir" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -gline-tables-only" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O2 -gline-tables-only" \
    -DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=8 \
    -DVDBSLAB_SANITIZE="$san" -DVDBSLAB_BUILD_BENCHMARKS=OFF -DVDBSLAB_BUILD_PYTHON=OFF "$@" >/dev/null
}

# LeakSanitizer's stop-the-world tracer itself sometimes crashes at a process's exit ("Tracer caught
# signal 11 ... LeakSanitizer has encountered a fatal error", google/sanitizers#1353), after the
# test has passed and before any leak was looked for: a flake of the tool, not a finding. True when
# some report says so and none reports anything (a leak, ASan or UBSan report always says "ERROR:"
# or "runtime error"; the tracer's own line may be in a file of its own).
only_tracer_crashes() { # only_tracer_crashes <report dir>
  compgen -G "$1/*" >/dev/null || return 1
  grep -q "LeakSanitizer has encountered a fatal error" "$1"/* || return 1
  ! grep -q "ERROR:\|runtime error" "$1"/*
}

check_reports() { # check_reports <report dir> <what>
  if compgen -G "$1/*" >/dev/null; then
    echo "sanitize: $2 reported errors:" >&2
    cat "$1"/* >&2
    return 1
  fi
  echo "sanitize: $2: no sanitizer reports" >&2
}

if [ "$what" = address ] || [ "$what" = all ]; then
  start=$SECONDS
  configure build-asan address -DVDBSLAB_FUZZ=ON
  cmake --build build-asan -j"$jobs"
  reports=$root/build-asan/sanitizer-reports
  rm -rf "$reports" && mkdir -p "$reports"
  # Mesa's llvmpipe and EGL (not instrumented) keep allocations for the process lifetime.
  export LSAN_OPTIONS="suppressions=$root/tests/sanitizer/lsan.supp:print_suppressions=0"
  export ASAN_OPTIONS="log_path=$reports/asan:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1"
  export UBSAN_OPTIONS="log_path=$reports/ubsan:print_stacktrace=1:halt_on_error=1:suppressions=$root/tests/sanitizer/ubsan.supp"
  # Python (no instrumented module) and the installed-package test are covered by the main build.
  # A report fails its test after the test's own output says it passed (the report is written at
  # exit, to a file): print the reports before giving ctest's failure.
  status=0
  ctest --test-dir build-asan --output-on-failure -j"$jobs" --timeout 1800 -E '^(python_interop|embedding_package)$' || status=$?
  if [ "$status" -ne 0 ] && only_tracer_crashes "$reports"; then
    echo "sanitize: LeakSanitizer's tracer crashed at exit (a tool flake, no report); the failed tests once more:" >&2
    cat "$reports"/* >&2
    rm -rf "$reports" && mkdir -p "$reports"
    status=0
    ctest --test-dir build-asan --output-on-failure --timeout 1800 --rerun-failed || status=$?
  fi
  check_reports "$reports" "ASan + UBSan (unit, CLI and fuzz smoke tests)" || status=1
  [ "$status" -eq 0 ] || exit "$status"
  echo "sanitize: address build and tests took $((SECONDS - start)) s" >&2
fi

if [ "$what" = thread ] || [ "$what" = all ]; then
  start=$SECONDS
  configure build-tsan thread
  cmake --build build-tsan -j"$jobs" --target test_concurrency
  reports=$root/build-tsan/sanitizer-reports
  rm -rf "$reports" && mkdir -p "$reports"
  status=0
  TSAN_OPTIONS="log_path=$reports/tsan:halt_on_error=1:second_deadlock_stack=1:suppressions=$root/tests/sanitizer/tsan.supp" \
    build-tsan/tests/test_concurrency || status=$?
  check_reports "$reports" "TSan (concurrency tests)" || status=1
  [ "$status" -eq 0 ] || exit "$status"
  echo "sanitize: thread build and tests took $((SECONDS - start)) s" >&2
fi
