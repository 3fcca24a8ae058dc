#!/usr/bin/env bash
# The hardening runs of CI (README, Reliability), after scripts/run_tests.sh (which builds build/):
#   asan  ASan + UBSan build (gcc) in build_asan/: every unit test and every rostest (about 45 min on 2 cores)
#   asan-unit  the same build limited to btrf_unit_tests, without the end-to-end and tool tests (CI; minutes)
#   tsan  ThreadSanitizer build (clang, libomp with libarcher) in build_tsan/: the unit tests and the
#         no_model rostest (relocalizer_node and its worker thread); the fixture model is trained there by
#         the TSan build of btrf_train (OpenMP training)
#   fuzz  libFuzzer targets (clang, ASan + UBSan) in build_fuzz/: every seed corpus replayed, then
#         FUZZ_SECONDS (default 30) of fuzzing per target
#   soak  scripts/soak.sh for SOAK_SECONDS (default 30) on build/ (nodelet, with a manager restart)
#
#   bash scripts/run_hardening.sh [asan] [asan-unit] [tsan] [fuzz] [soak]   default: asan tsan fuzz soak
#   (.ci/run runs asan-unit fuzz soak: the full asan and tsan stages do not fit CI's time on 2 cores)
# Exit status: 1 when any stage fails (every stage runs); a summary with the time of each stage at the end.
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
STAGES=("$@")
[ ${#STAGES[@]} -eq 0 ] && STAGES=(asan tsan fuzz soak)
JOBS=$(nproc)
export OMP_WAIT_POLICY=PASSIVE
summary=()
status=0

configure() {  # folder, then cmake arguments; CC/CXX from the environment
  local dir=$1; shift
  mkdir -p "$dir"
  if ! cmake -S . -B "$dir" "$@" >"$dir/cmake.log" 2>&1; then cat "$dir/cmake.log"; return 1; fi
}

# Left out of the ASan run: evaluate_bag.test, whose pass criterion is throughput (at most 3 of 30 frames
# dropped at 5 Hz); the ASan build takes about 1 s per frame. The same nodelet code runs in the other rostests.
stage_asan() {
  CC=gcc CXX=g++ configure build_asan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=address -DCMAKE_BUILD_TYPE=None \
    -DCMAKE_CXX_FLAGS=-O1 || return 1
  cmake --build build_asan -j"$JOBS" >build_asan/build.log 2>&1 || { tail -40 build_asan/build.log; return 1; }
  # Unit tests with leak detection; a UBSan report aborts the test (-fno-sanitize-recover).
  ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  LSAN_OPTIONS=suppressions=$ROOT/test/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --test-dir build_asan --output-on-failure --timeout 900 -j"$JOBS" -E "rostest_.*evaluate_bag" || return 1
  ! grep -rlE "ERROR: AddressSanitizer|runtime error:|ERROR: LeakSanitizer" build_asan/ros_home/log 2>/dev/null ||
    { echo "asan: sanitizer reports in the rostest logs above"; return 1; }
}

# CI's ASan + UBSan stage: the core and its unit tests, less the end-to-end trainings and the tools (those repeat
# the same code on more data and take most of the full stage's time).
stage_asan-unit() {
  CC=gcc CXX=g++ configure build_asan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=address -DCMAKE_BUILD_TYPE=None \
    -DCMAKE_CXX_FLAGS=-O1 || return 1
  cmake --build build_asan -j"$JOBS" --target btrf_unit_tests >build_asan/build.log 2>&1 ||
    { tail -40 build_asan/build.log; return 1; }
  ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  LSAN_OPTIONS=suppressions=$ROOT/test/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1 \
    build_asan/devel/lib/btrf_relocalization/btrf_unit_tests --gtest_brief=1 \
      --gtest_filter='-*EndToEnd*:Tools*:*Redkitchen*:*RedKitchen*:*Rgb*EndToEnd*:*Synthetic*Tool*'
}

# Left out of the TSan run: the tests on the real redkitchen frames and of the tools (they repeat the
# trainings and relocalizations of the other tests on more data: minutes under TSan), the bag tools (not
# built) and the rostests that load the nodelet into Debian's uninstrumented nodelet manager.
TSAN_EXCLUDE="DatasetRedKitchen|^Tools\\.|SyntheticTool|NOT_BUILT|rostest_.*test_ros_(continuous|on_demand|bad_input|odom|base_frame|max_rate|reconfigure|evaluate_bag|slam_drift)"

stage_tsan() (  # a subshell: the exports below stay in this stage
  # The build runs TSan binaries too (btrf_make_synthetic and btrf_train make the fixture model): the same
  # environment for the build and the tests. libarcher makes libomp's barriers and tasks visible to TSan (no
  # OpenMP false positives); test/sanitizers/tsan.supp lists the documented reports in other libraries.
  export OMP_TOOL_LIBRARIES=/usr/lib/llvm-14/lib/libarcher.so  # libomp-14-dev
  export ARCHER_OPTIONS=verbose=0 OMP_NUM_THREADS=2
  export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$ROOT/test/sanitizers/tsan.supp"
  CC=clang CXX=clang++ configure build_tsan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=thread \
    -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 || return 1
  cmake --build build_tsan -j"$JOBS" --target btrf_unit_tests btrf_ros_unit_tests test_relocalizer_ros \
    relocalizer_node btrf_ros_test_fixture >build_tsan/build.log 2>&1 || { tail -40 build_tsan/build.log; return 1; }
  ctest --test-dir build_tsan --output-on-failure --timeout 1200 -j"$JOBS" \
      -E "$TSAN_EXCLUDE" || return 1
)

stage_fuzz() {
  bash scripts/fuzz.sh --seconds "${FUZZ_SECONDS:-30}"
}

stage_soak() {
  BUILD=build OUT=out/soak_ci bash scripts/soak.sh "${SOAK_SECONDS:-30}"
}

for s in "${STAGES[@]}"; do
  echo "=== hardening: $s"
  t0=$(date +%s)
  if "stage_$s"; then r=passed; else r=FAILED; status=1; fi
  summary+=("$s: $r in $(( $(date +%s) - t0 )) s")
  echo "=== hardening: $s $r"
done
printf '%s\n' "${summary[@]}"
exit $status
