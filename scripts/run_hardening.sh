#!/usr/bin/env bash
# The hardening runs of CI (README, Reliability), after scripts/run_tests.sh (which builds build/):
#   asan  ASan + UBSan build (gcc) in build_asan/: every unit test and every rostest (about 45 min on 2 cores)
#   asan-unit  the same build limited to btrf_unit_tests, without the end-to-end and tool tests (minutes)
#   asan-ci  CI's ASan + UBSan stage, in build_asan/: the unit tests of asan-unit, btrf_ros_unit_tests and the
#         rostests of the nodelet's worker thread, bad input and the services (ASAN_ROSTESTS), on the fixture
#         models of build/ (made by scripts/run_tests.sh: not retrained under ASan)
#   tsan  ThreadSanitizer build (clang, libomp with libarcher) in build_tsan/: the unit tests and the
#         no_model rostest (relocalizer_node and its worker thread); the fixture model is trained there by
#         the TSan build of btrf_train (OpenMP training)
#   tsan-ci  CI's TSan stage, in build_tsan/: the unit tests of OpenMP training, prediction and RANSAC
#         (TSAN_CI_FILTER), btrf_ros_unit_tests (latest-frame slot, statistics) and the no_model rostest
#         (relocalizer_node: worker thread, services, callbacks), on the fixture models of build/
#   fuzz  libFuzzer targets (clang, ASan + UBSan) in build_fuzz/: every seed corpus replayed, then
#         FUZZ_SECONDS (default 30) of fuzzing per target
#   soak  scripts/soak.sh for SOAK_SECONDS (default 30) on build/ (nodelet, with a manager restart)
#   noros the core and the non-ROS tools built without catkin (BTRF_WITH_ROS=OFF) in build_noros/, checked to
#         link no ROS library and run end to end on a small synthetic room (NOROS_UNIT=1: also the unit tests of
#         the tools and the options table)
#
#   bash scripts/run_hardening.sh [asan] [asan-unit] [asan-ci] [tsan] [tsan-ci] [fuzz] [soak] [noros]
#   default: asan tsan fuzz soak
#   (.ci/run runs ASAN_CI_UNIT=0 asan-ci, fuzz and noros: the others do not fit CI's 30 minutes on 2 cores; a
#   session that changes what they cover runs asan-ci (with its unit tests), tsan-ci and soak, or asan tsan)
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

# The full stages make their own fixture models and build the tools; the CI stages take build/'s fixture
# (CMakeLists.txt: BTRF_TEST_FIXTURE_DIR) and build only the targets they run.
# The full stages build every unit test file with full UBSan; the CI stages build btrf_unit_tests from the
# files of the tests they run only (CMakeLists.txt: BTRF_UNIT_TESTS_ONLY / _EXCLUDE) and asan-ci leaves out
# UBSan's null and alignment checks (BTRF_UBSAN_SKIP: half of gcc's compile time under ASan + UBSan).
OWN_FIXTURE=(-DBTRF_TEST_FIXTURE_DIR= -DBTRF_UNIT_TESTS_BUILD_TOOLS=ON -DBTRF_UNIT_TESTS_ONLY= -DBTRF_UNIT_TESTS_EXCLUDE=
  -DBTRF_UBSAN_SKIP=)
CI_FIXTURE=(-DBTRF_TEST_FIXTURE_DIR="$ROOT/build/test_fixture" -DBTRF_UNIT_TESTS_BUILD_TOOLS=OFF)
# The test files whose tests the filters below leave out entirely (asan-ci) or select (tsan-ci).
ASAN_CI_UNIT_EXCLUDE="test_end_to_end;test_tools"
ASAN_CI_UBSAN_SKIP=${ASAN_CI_UBSAN_SKIP-alignment,null}
TSAN_CI_UNIT_FILES="test_model_file;test_rgb_forest;test_ransac;test_rgb_pnp;test_forest;test_synthetic;test_live_learner"
ASAN_UNIT_FILTER='-*EndToEnd*:Tools*:ModelCompatibility*:*Redkitchen*:*RedKitchen*:*Rgb*EndToEnd*:*Synthetic*Tool*'
SANITIZER_REPORT='ERROR: AddressSanitizer|runtime error:|ERROR: LeakSanitizer|WARNING: ThreadSanitizer|ThreadSanitizer:'

# Fails when a sanitizer reported anything in the logs of the processes that rostest started (ros_home/log) or
# in ctest's log (the output="screen" nodes): a report at shutdown does not fail the test itself.
no_reports() {  # build folder
  local hits
  hits=$(grep -rlE "$SANITIZER_REPORT" "$1/ros_home/log" "$1/Testing/Temporary" 2>/dev/null)
  [ -z "$hits" ] && return 0
  echo "$1: sanitizer reports in:"; echo "$hits"
  grep -rhE -A30 "$SANITIZER_REPORT" $hits | head -200
  return 1
}

mark() { echo "--- $(date +%T) $*"; }  # the time of each step of a stage in the log

# Runs a gtest binary with its flags; fails when it fails or when its filter selected no test (a filter that
# no longer matches the files built would otherwise pass with 0 tests).
run_gtest() {
  local log rc
  log=$(mktemp)
  "$@" 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  grep -qE '^\[  PASSED  \] [1-9][0-9]* test|^\[  FAILED  \]' "$log" || { echo "$1: no test ran"; rc=1; }
  rm -f "$log"
  return "$rc"
}

configure() {  # folder, then cmake arguments; CC/CXX from the environment; through ccache (CCACHE_DIR) when it is there
  local dir=$1; shift
  mkdir -p "$dir"
  local launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  export CCACHE_DIR=${CCACHE_DIR:-$ROOT/build_ccache}
  if ! cmake -S . -B "$dir" "${launcher[@]}" "$@" >"$dir/cmake.log" 2>&1; then cat "$dir/cmake.log"; return 1; fi
}

# Left out of the ASan run: evaluate_bag.test, whose pass criterion is throughput (at most 3 of 30 frames
# dropped at 5 Hz), and learn.test and learn_on_demand.test, whose criteria need the release build's speed
# (training frames learnt at 15 Hz, the first pose within 5 s of the first keyframe); the ASan build takes about
# 1 s per frame. The same nodelet code runs in the other rostests.
stage_asan() {
  CC=gcc CXX=g++ configure build_asan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=address -DCMAKE_BUILD_TYPE=None \
    -DCMAKE_CXX_FLAGS=-O1 "${OWN_FIXTURE[@]}" || return 1
  { cmake --build build_asan -j"$JOBS" && cmake --build build_asan -j"$JOBS" --target tests; } >build_asan/build.log 2>&1 ||
    { tail -40 build_asan/build.log; return 1; }
  # Unit tests with leak detection; a UBSan report aborts the test (-fno-sanitize-recover).
  ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  LSAN_OPTIONS=suppressions=$ROOT/test/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --test-dir build_asan --output-on-failure --timeout 900 -j"$JOBS" -E "rostest_.*(evaluate_bag|learn)" || return 1
  ! grep -rlE "ERROR: AddressSanitizer|runtime error:|ERROR: LeakSanitizer" build_asan/ros_home/log 2>/dev/null ||
    { echo "asan: sanitizer reports in the rostest logs above"; return 1; }
}

# CI's ASan + UBSan stage: the core and its unit tests, less the end-to-end trainings and the tools (those repeat
# the same code on more data and take most of the full stage's time).
stage_asan-unit() {
  CC=gcc CXX=g++ configure build_asan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=address -DCMAKE_BUILD_TYPE=None \
    -DCMAKE_CXX_FLAGS=-O1 "${OWN_FIXTURE[@]}" || return 1
  cmake --build build_asan -j"$JOBS" --target btrf_unit_tests >build_asan/build.log 2>&1 ||
    { tail -40 build_asan/build.log; return 1; }
  ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  LSAN_OPTIONS=suppressions=$ROOT/test/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1 \
    build_asan/devel/lib/btrf_relocalization/btrf_unit_tests --gtest_brief=1 \
      --gtest_filter="$ASAN_UNIT_FILTER"
}

# CI's ASan + UBSan stage: what asan-unit runs, btrf_ros_unit_tests, and the rostests of the nodelet in Debian's
# nodelet manager (ASan runtime preloaded, CMakeLists.txt) that cover its worker thread, the latest-frame
# hand-over, bad input, the services, odometry, base_frame, max_rate, dynamic_reconfigure and the RGB-only model.
# Not here: slam_drift (its own test node, one more ASan build) and evaluate_bag (throughput; see stage_asan).
ASAN_ROSTESTS=${ASAN_ROSTESTS:-continuous|bad_input|no_model|odom|on_demand|base_frame|max_rate|reconfigure|rgb_only}
stage_asan-ci() {
  CC=gcc CXX=g++ configure build_asan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=address -DCMAKE_BUILD_TYPE=None \
    -DCMAKE_CXX_FLAGS=-O1 -DCMAKE_UNITY_BUILD=ON "${CI_FIXTURE[@]}" -DBTRF_UNIT_TESTS_ONLY= -DBTRF_UNIT_TESTS_EXCLUDE="$ASAN_CI_UNIT_EXCLUDE" \
    -DBTRF_UBSAN_SKIP="$ASAN_CI_UBSAN_SKIP" || return 1
  # ASAN_CI_UNIT=0 (.ci/run): the nodelet's unit tests and rostests only, not btrf_unit_tests (CI's time,
  # docs/reliability.md; the fuzz stage runs the file parsers under ASan + UBSan, the rostests the pipeline).
  local targets=btrf_sanitizer_ci_targets
  [ "${ASAN_CI_UNIT:-1}" = 0 ] && targets=btrf_sanitizer_ros_targets
  cmake --build build_asan -j"$JOBS" --target "$targets" >build_asan/build.log 2>&1 || { tail -40 build_asan/build.log; return 1; }
  mark "asan-ci: built; unit tests"
  local rc=0
  if [ "${ASAN_CI_UNIT:-1}" != 0 ]; then
  ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  LSAN_OPTIONS=suppressions=$ROOT/test/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1 \
    run_gtest build_asan/devel/lib/btrf_relocalization/btrf_unit_tests --gtest_brief=1 --gtest_filter="$ASAN_UNIT_FILTER" || rc=1
  fi
  ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  LSAN_OPTIONS=suppressions=$ROOT/test/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1 \
    run_gtest build_asan/devel/lib/btrf_relocalization/btrf_ros_unit_tests --gtest_brief=1 || rc=1
  mark "asan-ci: rostests"
  rm -rf build_asan/ros_home/log
  UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --test-dir build_asan --output-on-failure --timeout 600 -j"$JOBS" \
      -R "rostest_.*test_ros_($ASAN_ROSTESTS)\.test$" || rc=1
  no_reports build_asan || rc=1
  return $rc
}

# Left out of the TSan run: the tests on the real redkitchen frames and of the tools (they repeat the
# trainings and relocalizations of the other tests on more data: minutes under TSan), the bag tools (not
# built), the rostests that load the nodelet into Debian's uninstrumented nodelet manager, and learn_on_demand
# (excluded with learn: learning at 15 Hz needs the release build's speed).
TSAN_EXCLUDE="DatasetRedKitchen|^Tools\\.|SyntheticTool|NOT_BUILT|rostest_.*test_ros_(continuous|on_demand|bad_input|odom|base_frame|max_rate|reconfigure|evaluate_bag|slam_drift|learn)"

stage_tsan() (  # a subshell: the exports below stay in this stage
  # The build runs TSan binaries too (btrf_make_synthetic and btrf_train make the fixture model): the same
  # environment for the build and the tests. libarcher makes libomp's barriers and tasks visible to TSan (no
  # OpenMP false positives); test/sanitizers/tsan.supp lists the documented reports in other libraries.
  export OMP_TOOL_LIBRARIES=/usr/lib/llvm-14/lib/libarcher.so  # libomp-14-dev
  export ARCHER_OPTIONS=verbose=0 OMP_NUM_THREADS=2
  # ignore_noninstrumented_modules=1: see stage_tsan-ci.
  export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 ignore_noninstrumented_modules=1 suppressions=$ROOT/test/sanitizers/tsan.supp"
  CC=clang CXX=clang++ configure build_tsan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=thread \
    -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 "${OWN_FIXTURE[@]}" || return 1
  cmake --build build_tsan -j"$JOBS" --target btrf_unit_tests btrf_ros_unit_tests test_relocalizer_ros \
    relocalizer_node btrf_ros_test_fixture >build_tsan/build.log 2>&1 || { tail -40 build_tsan/build.log; return 1; }
  ctest --test-dir build_tsan --output-on-failure --timeout 1200 -j"$JOBS" \
      -E "$TSAN_EXCLUDE" || return 1
)

# CI's TSan stage: the unit tests that run OpenMP training (1 and 2 threads, depth and RGB forests), RANSAC
# (Kabsch and PnP, 1 and 2 threads), backtracking, the model files and the synthetic renderer (TSAN_CI_FILTER),
# the live learner (its training and map threads against the frames that feed it, learning/live_learner.h),
# btrf_ros_unit_tests (the latest-frame slot between a callback and the worker, the statistics) and the
# no_model rostest: the TSan relocalizer_node (worker thread, service and subscriber callbacks, ~load_model, the
# OpenMP forest prediction and RANSAC of each frame) against the TSan test node. Not here: the end-to-end
# trainings (EndToEnd.SyntheticSceneIsRelocalized: 80 s in the release build; RgbEndToEnd.* over a minute under
# TSan) and the tool tests.
TSAN_CI_FILTER=${TSAN_CI_FILTER:-ModelFile.*:Kabsch.*:PreemptiveRansac.*:PnpRansac.*:RgbForest.*:*Backtracking.*:Forest.*:SyntheticScene.*:LiveLearner.*:-*Tool*}
# ignore_noninstrumented_modules=1: calls into the TSan runtime from uninstrumented libraries (roscpp, OpenCV
# and its TBB threads, libomp) are not checked; without it roscpp alone gave a new lock-order or race report
# inside roscpp in each run (its TCP transport's locks, its timers), and OpenCV's SIFT one on TBB's threads. The
# package's own code stays checked. The rostest's verdict counts too: its frames are those of the gcc fixture
# model's scene (the synthetic renderer draws in the same order with every compiler since 00e8a99; before, the
# clang builds rendered another scene and frame 12 missed NoModel's 5 cm bound). Sanitizer reports and a node
# that dies fail the stage as well.
stage_tsan-ci() (  # a subshell, as stage_tsan
  export OMP_TOOL_LIBRARIES=/usr/lib/llvm-14/lib/libarcher.so
  export ARCHER_OPTIONS=verbose=0 OMP_NUM_THREADS=2
  export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 ignore_noninstrumented_modules=1 suppressions=$ROOT/test/sanitizers/tsan.supp"
  CC=clang CXX=clang++ configure build_tsan -DCATKIN_ENABLE_TESTING=ON -DBTRF_SANITIZE=thread \
    -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 -DCMAKE_UNITY_BUILD=ON "${CI_FIXTURE[@]}" -DBTRF_UNIT_TESTS_ONLY="$TSAN_CI_UNIT_FILES" \
    -DBTRF_UNIT_TESTS_EXCLUDE= || return 1
  cmake --build build_tsan -j"$JOBS" --target btrf_sanitizer_ci_targets >build_tsan/build.log 2>&1 || { tail -40 build_tsan/build.log; return 1; }
  mark "tsan-ci: built; unit tests"
  rc=0
  run_gtest build_tsan/devel/lib/btrf_relocalization/btrf_unit_tests --gtest_brief=1 --gtest_filter="$TSAN_CI_FILTER" || rc=1
  run_gtest build_tsan/devel/lib/btrf_relocalization/btrf_ros_unit_tests --gtest_brief=1 || rc=1
  mark "tsan-ci: rostest"
  rm -rf build_tsan/ros_home/log
  ctest --test-dir build_tsan --output-on-failure --timeout 600 -R "rostest_.*test_ros_no_model\.test$" || rc=1
  no_reports build_tsan || rc=1
  ! grep -rlE "\[relocalizer-[0-9]+\] process has died|Segmentation fault" build_tsan/ros_home/log \
      build_tsan/Testing/Temporary 2>/dev/null || { echo "tsan-ci: relocalizer_node died in the no_model rostest"; rc=1; }
  exit $rc
)

# The core modules and the non-ROS tools without catkin or any ROS package (BTRF_WITH_ROS=OFF, the prerequisite
# of a ROS 2 wrapper): configure, build the dataset, training and evaluation tools, check that they link no ROS
# library, and run them end to end on a small synthetic room (a floor of 50 % of its test frames within
# 5 cm / 5 deg; 66.7 % measured). The unit tests of the tools and the options table are not built here (CI
# time): NOROS_UNIT=1 adds them.
stage_noros() (
  set -e
  mkdir -p build_noros
  # Through build/'s compiler cache (scripts/build.sh): the core's objects are those of build/.
  export CCACHE_DIR=${CCACHE_DIR:-$ROOT/build_ccache}
  cmake -S . -B build_noros -DBTRF_WITH_ROS=OFF -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER=ccache \
    >build_noros/build.log 2>&1 ||
    { cat build_noros/build.log; exit 1; }
  ! grep -i catkin build_noros/CMakeCache.txt | grep -v "^//" | grep "catkin_DIR:PATH=/" >/dev/null ||
    { echo "noros: the configure found catkin"; exit 1; }
  local targets=(btrf_make_synthetic btrf_train btrf_evaluate)
  [ "${NOROS_UNIT:-0}" = 1 ] && targets+=(btrf_unit_tests)
  cmake --build build_noros -j"$JOBS" --target "${targets[@]}" >>build_noros/build.log 2>&1 ||
    { tail -50 build_noros/build.log; exit 1; }
  local bin=build_noros/bin work=build_noros/smoke
  for t in btrf_make_synthetic btrf_train btrf_evaluate; do
    ! ldd "$bin/$t" | grep -E "lib(roscpp|rosbag|cv_bridge|tf2|catkin)" ||
      { echo "noros: $t links a ROS library"; exit 1; }
  done
  rm -rf "$work"
  "$bin/btrf_make_synthetic" --out "$work/scene" --frames 60 --width 320 --height 240 --block 10 --seed 1 >/dev/null
  "$bin/btrf_train" --dataset "$work/scene" --split "$work/scene/train.txt" --out "$work/scene.btrf" --trees 3 --pixels 1500 \
    --seed 1 --quiet
  "$bin/btrf_evaluate" --model "$work/scene.btrf" --dataset "$work/scene" --split "$work/scene/test.txt" \
    --json "$work/result.json" --quiet >/dev/null
  python3 -c "import json, sys; r = json.load(open('$work/result.json')); print('noros: synthetic room, %.1f %% within 5 cm / 5 deg' % r['pct_5cm_5deg']); sys.exit(r['pct_5cm_5deg'] < 50)" ||
    { echo "noros: the ROS-free tools relocalize fewer than 50 % of the synthetic test frames (67 % when measured)"; exit 1; }
  if [ "${NOROS_UNIT:-0}" = 1 ]; then
    build_noros/bin/btrf_unit_tests --gtest_brief=1 --gtest_filter='OptionsTable.*:ModelCompatibility.*:Tools.*'
  fi
)

stage_fuzz() {
  bash scripts/fuzz.sh --seconds "${FUZZ_SECONDS:-30}"
}

stage_soak() {
  BUILD=build OUT=out/soak_ci bash scripts/soak.sh "${SOAK_SECONDS:-30}"
}

for s in "${STAGES[@]}"; do
  echo "=== hardening: $s ($(date +%T))"
  t0=$(date +%s)
  if "stage_$s"; then r=passed; else r=FAILED; status=1; fi
  summary+=("$s: $r in $(( $(date +%s) - t0 )) s")
  echo "=== hardening: $s $r"
done
printf '%s\n' "${summary[@]}"
exit $status
