#!/usr/bin/env bash
# Builds the whole test suite with AddressSanitizer + UndefinedBehaviorSanitizer into
# build-asan/ and runs it. Any sanitizer report fails the test that triggered it.
# -O1 and line tables only: the sanitizers' advice, and a build that fits CI on 2 cores;
# no NDEBUG, so assertions run too. The dependencies come from scripts/install-deps.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=None -DMOCAP_SANITIZE=address,undefined \
  -DMOCAP_BUILD_BENCHMARKS=OFF -DCMAKE_CXX_FLAGS="-O1 -g1 -fno-sanitize-recover=undefined" >/dev/null
cmake --build build-asan -j "$(nproc)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build-asan --output-on-failure -j "$(nproc)"
