#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (+ AddressSanitizer, UndefinedBehaviorSanitizer) and
# runs each for FUZZ_SECONDS (default 60) from a copy of its committed seed corpus, as many at
# once as there are cores.
# Exit status 1 if any target crashes; the crashing input is left in build-fuzz/crashes/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${FUZZ_SECONDS:-60}
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DMOCAP_FUZZ=ON -DMOCAP_SANITIZE=address,undefined >/dev/null
targets=$(sed -n 's/^mocap_add_fuzzer(\([a-z0-9_]*\).*/\1/p' tests/fuzz/CMakeLists.txt)
cmake --build build-fuzz -j "$(nproc)" --target $targets
mkdir -p build-fuzz/crashes
# One target per core at a time (libFuzzer runs on one thread): the same time per target in
# 1/nproc of the wall time.
run_one() {
  local t=$1 corpus=build-fuzz/corpus/$1
  rm -rf "$corpus" && mkdir -p "$corpus"
  cp -r tests/fuzz/corpus/"${t%_fuzz}"/. "$corpus"/
  if [ -d tests/fuzz/regressions/"${t%_fuzz}" ]; then
    cp -r tests/fuzz/regressions/"${t%_fuzz}"/. "$corpus"/
  fi
  if UBSAN_OPTIONS=halt_on_error=1 ./build-fuzz/tests/fuzz/"$t" -max_total_time="$seconds" \
       -max_len=65536 -artifact_prefix=build-fuzz/crashes/"$t"- -print_final_stats=1 "$corpus" \
       2>build-fuzz/"$t".log; then
    echo "fuzz: $t passed $seconds s: $(grep -E "stat::number_of_executed_units" build-fuzz/"$t".log | tail -1)"
  else
    echo "fuzz: $t FAILED (see build-fuzz/$t.log and build-fuzz/crashes/)"
    tail -40 build-fuzz/"$t".log
    return 1
  fi
}
status=0
running=0
for t in $targets; do
  echo "fuzz: $t for ${seconds}s"
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$(nproc)" ]; then
    wait -n || status=1
    running=$((running - 1))
  fi
done
while [ "$running" -gt 0 ]; do
  wait -n || status=1
  running=$((running - 1))
done
exit $status
