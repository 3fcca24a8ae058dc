#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan) into build_fuzz/ and, for each target, replays its seed
# corpus fuzz/corpus/<target>/ (every file must pass), then fuzzes it for a bounded time.
#
#   bash scripts/fuzz.sh [--seconds N] [--jobs J] [TARGET...]     default: every target, 30 s each
#   bash scripts/fuzz.sh --seconds 0                              replay the corpus only
#
# New inputs go to build_fuzz/corpus_work/<target>/ (seeded from the repository corpus, never written back);
# a crash, hang (10 s), leak or out-of-memory (2 GB) leaves its input in build_fuzz/artifacts/<target>/ and
# makes the script exit 1. One summary line per target: executions, corpus size, result
# (also in build_fuzz/fuzz_summary.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SECONDS_PER_TARGET=30
TARGETS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) SECONDS_PER_TARGET="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) TARGETS+=("$1"); shift ;;
  esac
done
ALL_TARGETS=(fuzz_model_file fuzz_rgb_model_file fuzz_pose_text fuzz_flat_dataset fuzz_split fuzz_tum fuzz_twelve_scenes fuzz_colmap fuzz_nvm
  fuzz_cambridge fuzz_ros_frame)
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=("${ALL_TARGETS[@]}")

BUILD=${BTRF_FUZZ_BUILD:-build_fuzz}
mkdir -p "$BUILD"
if [ ! -f "$BUILD/Makefile" ]; then  # configured, and the generation finished
  launcher=()  # through ccache (CCACHE_DIR, default build_ccache/) when it is there
  command -v ccache >/dev/null && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  export CCACHE_DIR=${CCACHE_DIR:-$PWD/build_ccache}
  if ! CC=clang CXX=clang++ cmake -S . -B "$BUILD" "${launcher[@]}" -DBTRF_FUZZ=ON -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 -DCMAKE_UNITY_BUILD=ON \
      >"$BUILD/cmake.log" 2>&1; then
    cat "$BUILD/cmake.log"; exit 1
  fi
fi
cmake --build "$BUILD" -j"$(nproc)" --target "${TARGETS[@]}" >"$BUILD/build.log" 2>&1 || { tail -50 "$BUILD/build.log"; exit 1; }

# The dataset targets write their files into a scratch folder: keep it in memory when possible.
if [ -z "${TMPDIR:-}" ] && [ -d /dev/shm ] && [ -w /dev/shm ]; then export TMPDIR=/dev/shm; fi
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
: >"$BUILD/fuzz_summary.txt"
status=0
for t in "${TARGETS[@]}"; do
  bin="$BUILD/fuzz/$t"
  seeds="$ROOT/fuzz/corpus/$t"
  work="$BUILD/corpus_work/$t"
  artifacts="$BUILD/artifacts/$t"
  mkdir -p "$work" "$artifacts"
  log="$BUILD/$t.log"
  max_len=4096
  case "$t" in fuzz_model_file | fuzz_rgb_model_file) max_len=65536 ;; esac  # a model with a few leaves
  flags=(-rss_limit_mb=2048 -timeout=10 -max_len=$max_len -artifact_prefix="$artifacts/" -print_final_stats=1)
  # FUZZ_SEED and FUZZ_RUNS (CI): a fixed seed and a fixed number of executions instead of a time budget make the
  # run reproducible: the same inputs are tried on every machine, so CI fails only on a change of the code.
  [ -n "${FUZZ_SEED:-}" ] && flags+=(-seed="$FUZZ_SEED")
  budget=(-max_total_time="$SECONDS_PER_TARGET")
  [ -n "${FUZZ_RUNS:-}" ] && budget=(-runs="$FUZZ_RUNS")
  # Replay: every seed (the regression inputs included) runs once and must not crash.
  if ! "$bin" "${flags[@]}" -runs=0 "$seeds" >"$log.replay" 2>&1; then
    echo "$t: corpus replay FAILED (see $log.replay)" | tee -a "$BUILD/fuzz_summary.txt"
    tail -30 "$log.replay"; status=1; continue
  fi
  replayed=$(find "$seeds" -type f | wc -l)
  if [ "$SECONDS_PER_TARGET" -eq 0 ]; then
    echo "$t: replayed $replayed corpus files: ok" | tee -a "$BUILD/fuzz_summary.txt"
    continue
  fi
  t0=$(date +%s)
  if "$bin" "${flags[@]}" "${budget[@]}" "$work" "$seeds" >"$log" 2>&1; then
    result=ok
  else
    result="FAILED (artifacts in $artifacts, log $log)"; status=1; tail -40 "$log"
  fi
  elapsed=$(( $(date +%s) - t0 ))
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -1)
  echo "$t: replayed $replayed corpus files, fuzzed $elapsed s, ${execs:-?} executions, peak ${rss:-?} MB," \
       "$(find "$work" -type f | wc -l) inputs in the working corpus: $result" | tee -a "$BUILD/fuzz_summary.txt"
done
exit $status
