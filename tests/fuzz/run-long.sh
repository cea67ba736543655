#!/usr/bin/env bash
# Long fuzz runs (docs/reliability.md): each target for SECONDS (default 600), JOBS at a time
# (libFuzzer's fork mode with one worker, going on past crashes, OOMs and timeouts so that a run
# lasts its full time and counts its distinct findings; each finding's input is kept)
# (default: the core count), from its seed corpus into a scratch corpus; prints a markdown table
# of the figures (executions, exec/s, coverage, features, corpus, findings) and keeps each log in
# BUILD/tests/fuzz/long/. Usage: tests/fuzz/run-long.sh [BUILD=build-asan] [SECONDS] [JOBS]
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="$(cd "${1:-build-asan}" && pwd)"
seconds=${2:-600}
jobs=${3:-$(nproc)}
out="$build/tests/fuzz/long"
mkdir -p "$out"
export LSAN_OPTIONS="suppressions=$here/../sanitizer/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$here/../sanitizer/ubsan.supp"
# FUZZ_TARGETS: the targets to run (default all); FUZZ_SUMMARY_ONLY=1: only print the table of the
# logs already in BUILD/tests/fuzz/long/.
read -r -a targets <<<"${FUZZ_TARGETS:-fuzz_text fuzz_nifti fuzz_meta_nrrd fuzz_dicom fuzz_asset}"
run() {
  local t=$1
  rm -rf "$out/$t.corpus" && mkdir -p "$out/$t.corpus"
  "$build/tests/fuzz/$t" -fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1 \
    -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=20 \
    -artifact_prefix="$out/$t-" "$out/$t.corpus" "$here/corpus/$t" >"$out/$t.log" 2>&1
  echo $? >"$out/$t.rc"
}
for t in "${targets[@]}"; do
  [ "${FUZZ_SUMMARY_ONLY:-0}" = 1 ] && break
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 1; done
  run "$t" &
done
wait
echo "| target | seconds | executions | exec/s | coverage (edges) | features | corpus | crashes / OOMs / timeouts |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
status=0
for t in "${targets[@]}"; do
  log="$out/$t.log"
  # fork mode's progress line: "#N: cov: C ft: F corp: K exec/s: E oom/timeout/crash: O/T/X time: S"
  last=$(grep -E '^#[0-9]+: cov:' "$log" | tail -1)
  execs=$(sed -nE 's/^#([0-9]+):.*/\1/p' <<<"$last")
  rate=$(( ${execs:-0} / seconds )) # the average; the line holds the last job's rate
  cov=$(sed -nE 's/.* cov: ([0-9]+).*/\1/p' <<<"$last")
  ft=$(sed -nE 's/.* ft: ([0-9]+).*/\1/p' <<<"$last")
  corp=$(sed -nE 's/.* corp: ([0-9]+).*/\1/p' <<<"$last")
  otc=$(sed -nE 's/.* oom\/timeout\/crash: ([0-9]+)\/([0-9]+)\/([0-9]+).*/\3 \/ \1 \/ \2/p' <<<"$last")
  [ "$(cat "$out/$t.rc")" = 0 ] || status=1
  echo "| \`$t\` | $seconds | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | ${corp:-?} | ${otc:-?} |"
done
exit $status
