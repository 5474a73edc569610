#!/usr/bin/env bash
# Builds pbn's libFuzzer targets with clang (ASan + UBSan, coverage-instrumented libraries) and
# runs each for SECONDS (default 60) on its seed corpus; prints executions per second and the
# total. A crash stops the run with its input saved in build-fuzz/crashes/ (make it a regression
# test: test/test_fuzz_regressions.cpp replays fuzz/regressions/).
#   scripts/fuzz.sh [SECONDS] [TARGET...]      targets: datagram canopen config lcm_log streams
# PBN_FUZZ_SEED (default 1) fixes libFuzzer's seed, so that a run on a fresh corpus is the same
# sequence of inputs on every machine (CI's 15 s are the first part of a longer run here, and a CI
# failure can be replayed); PBN_FUZZ_SEED=0 draws a new seed each run, for exploring.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
secs=${1:-60}
seed=${PBN_FUZZ_SEED:-1}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(datagram canopen config lcm_log streams)
build=${PBN_FUZZ_BUILD_DIR:-$root/build-fuzz}
"$root/scripts/setup-deps.sh"
mkdir -p "$build"
CXX=clang++ CC=clang cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPBN_FUZZ=ON -DPBN_BUILD_TESTS=OFF -DPBN_BUILD_APPS=OFF \
  >"$build/configure.log" 2>&1 || { cat "$build/configure.log"; exit 1; }
cmake --build "$build" -j "$(nproc)" --target $(printf 'fuzz_%s ' "${targets[@]}") >"$build/build.log" 2>&1 || { tail -30 "$build/build.log"; exit 1; }
mkdir -p "$build/crashes"
status=0
for t in "${targets[@]}"; do
  work=$build/corpus/$t
  mkdir -p "$work"
  log=$build/fuzz_$t.log
  # The seed corpus is read-only input; new interesting inputs go to the work corpus. The config
  # target's seeds are the project's own scenario and bench files, not copies of them.
  seeds=()
  [ -d "$root/fuzz/corpus/$t" ] && seeds+=("$root/fuzz/corpus/$t")
  [ "$t" = config ] && seeds+=("$root/scenarios" "$root/config")
  if ! "$build/fuzz/fuzz_$t" -max_total_time="$secs" -seed="$seed" -print_final_stats=1 -artifact_prefix="$build/crashes/${t}-" \
       -timeout=10 -rss_limit_mb=2048 "$work" "${seeds[@]}" >"$log" 2>&1; then
    echo "fuzz_$t: FAILED, see $log and $build/crashes/"; status=1
    # CI keeps only what is printed: the report (its cause, stack and the input, base64) goes there.
    grep -v -E "^#[0-9]+[[:space:]]+(NEW|REDUCE|pulse|INITED)" "$log" | tail -n 60 | sed "s/^/  fuzz_$t| /"
  fi
  execs=$(grep -m1 "stat::number_of_executed_units" "$log" | awk '{print $2}')
  rate=$(grep -m1 "stat::average_exec_per_sec" "$log" | awk '{print $2}')
  cov=$(grep -E "^#[0-9]+.*cov:" "$log" | tail -1 | sed -E 's/.*cov: ([0-9]+).*/\1/')
  used=$(grep -m1 -E "^INFO: Seed: " "$log" | awk '{print $3}')
  echo "fuzz_$t: ${execs:-?} executions in ${secs} s (${rate:-?}/s), coverage ${cov:-?} edges, corpus $(ls "$work" | wc -l) + $(find "${seeds[@]}" -type f | wc -l) seeds, seed ${used:-?}"
done
exit $status
