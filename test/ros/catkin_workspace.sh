#!/usr/bin/env bash
# The package in a catkin workspace, as a user builds it (ctest: catkin_workspace):
#   bash test/ros/catkin_workspace.sh SOURCE_DIR [WORK_DIR]
# WORK_DIR (default: a new folder in ${TMPDIR:-/tmp}, removed when the test passes) must be outside SOURCE_DIR:
# roslaunch and rospack would find the clones' launch files and package.xml beside the package's own.
# 1. docs/ros.md's workspace block (WORK_DIR/home/ws, a clean clone of SOURCE_DIR's HEAD in src/): catkin_make,
#    catkin_make install, rosrun btrf_train --help from the install space; the libraries, the nodelet and the
#    tools are built, no test executable and no fixture model (they belong to the `tests` target);
# 2. from the install space only (its setup.bash): rosrun btrf_relocalization of the
#    tools on a small synthetic room (make it, train, evaluate: a floor of 50 % within 5 cm / 5 deg) and rospack
#    / pluginlib's view of the nodelet;
# 3. catkin build (catkin-tools) in WORK_DIR/ws_build with another clean clone: the same build (through the
#    compiler cache of step 1), and `catkin build --make-args run_tests_btrf_relocalization_gtest_btrf_ros_unit_tests`
#    runs a gtest suite through catkin's run_tests machinery (xunit file checked).
# The workspaces build with -O1 (CMAKE_BUILD_TYPE=None): this checks the build system, not the speed.
# Uncommitted changes of SOURCE_DIR are not in the clones: the test builds what is committed.
set -euo pipefail
src=$(cd "$1" && pwd)
if [ -n "${2:-}" ]; then
  work=$2
  rm -rf "$work"
  mkdir -p "$work"
  work=$(cd "$work" && pwd)
  remove_work=0
else
  work=$(mktemp -d "${TMPDIR:-/tmp}/btrf_catkin_workspace.XXXXXX")
  remove_work=1
fi
case "$work/" in "$src"/*) echo "catkin_workspace: WORK_DIR $work is inside $src"; exit 1 ;; esac
step() { echo "--- catkin_workspace: $* ($(date +%T))"; }
fail() { echo "catkin_workspace: FAILED: $* (the workspaces are in $work)"; exit 1; }

# One compiler cache for both workspaces, paths relative to WORK_DIR: home/ws and ws_build compile the same
# files from the same relative places, so the second build is mostly cache hits.
export CCACHE_DIR=${BTRF_WORKSPACE_CCACHE_DIR:-$work/ccache} CCACHE_BASEDIR=$work CCACHE_NOHASHDIR=1
cmake_args=(-DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 -DCMAKE_CXX_COMPILER_LAUNCHER=ccache
  -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3)
jobs=$(nproc)

# docs/ros.md's workspace block, verbatim but for the clone's path (this source) and HOME (WORK_DIR/home), and
# without its last line (catkin_make run_tests: every rostest again, about 10 min; step 3 runs a gtest suite
# through the same run_tests machinery, ctest runs the rostests): clone, catkin_make, catkin_make install,
# rosrun from the install space. The flags come from the environment (CMake reads CMAKE_BUILD_TYPE,
# CMAKE_CXX_COMPILER_LAUNCHER and CXXFLAGS there), so the commands stay as documented.
step "catkin_make (docs/ros.md's workspace block)"
block=$(awk '/^```/ { if (inside) exit; inside = 1; next }
             inside && started { print; next }
             inside && /^mkdir -p ~\/ws\/src/ { started = 1; print }' "$src/docs/ros.md")
[ -n "$block" ] || fail "no workspace block (mkdir -p ~/ws/src ...) in docs/ros.md"
case $(tail -1 <<<"$block") in "catkin_make run_tests"*) ;; *) fail "the workspace block of docs/ros.md no longer ends with catkin_make run_tests: update this test" ;; esac
block=$(sed '$d' <<<"$block")
ln -s "$src" "$work/btrf_relocalization"   # the clone is src/btrf_relocalization, as for a user, whatever SOURCE_DIR's name
block=${block//\/path\/to\/btrf_relocalization/$work/btrf_relocalization}
echo "$block" | sed 's/^/  $ /'
mkdir -p "$work/home"
(export HOME=$work/home CMAKE_BUILD_TYPE=None CXXFLAGS=-O1 CMAKE_CXX_COMPILER_LAUNCHER=ccache MAKEFLAGS=-j$jobs
 set +u -eo pipefail   # setup.bash reads unset variables
 eval "$block") >"$work/catkin_make.log" 2>&1 || { tail -40 "$work/catkin_make.log"; fail "docs/ros.md's workspace block"; }
grep -q "btrf_train --bag BAG" "$work/catkin_make.log" || fail "rosrun btrf_relocalization btrf_train --help printed no usage"
ws=$work/home/ws
lib=$ws/devel/lib/btrf_relocalization
for t in btrf_train btrf_evaluate btrf_make_synthetic relocalizer_node; do
  [ -x "$lib/$t" ] || fail "catkin_make did not build $t"
done
[ -e "$ws/devel/lib/libbtrf_ros.so" ] || fail "catkin_make did not build the nodelet library"
for t in btrf_unit_tests btrf_ros_unit_tests test_relocalizer_ros test_slam_drift btrf_soak_harness; do
  [ ! -e "$lib/$t" ] || fail "catkin_make built the test executable $t (tests belong to the tests target)"
done
[ ! -e "$ws/build/btrf_relocalization/test_fixture/synthetic_320x240.btrf" ] ||
  fail "catkin_make trained the rostest fixture model (it belongs to the tests target)"

step "the install space"
install=$ws/install
[ -f "$install/setup.bash" ] || fail "no install/setup.bash"
# From the install space alone: a fresh shell that sources only install/setup.bash. No `| grep -q` under pipefail:
# grep -q leaving at the first match gives the writer (ldd, rospack) a broken pipe, and the pipeline fails at random.
env -i HOME="$HOME" PATH=/usr/bin:/bin bash -c "
  source '$install/setup.bash'
  set -euo pipefail
  [ \"\$(rospack find btrf_relocalization)\" = '$install/share/btrf_relocalization' ] ||
    { echo \"rospack finds \$(rospack find btrf_relocalization), not the install space\"; exit 1; }
  rospack plugins --attrib=plugin nodelet | grep '$install/share/btrf_relocalization/nodelet_plugins.xml' >/dev/null ||
    { echo 'the nodelet plugin is not exported from the install space'; exit 1; }
  [ -f '$install/share/btrf_relocalization/launch/relocalizer.launch' ] || { echo 'no launch files installed'; exit 1; }
  [ -f '$install/share/btrf_relocalization/config/relocalizer.yaml' ] || { echo 'no config installed'; exit 1; }
  [ -f '$install/include/btrf/forest/forest.h' ] || { echo 'no headers installed'; exit 1; }
  cd '$work'
  rosrun btrf_relocalization btrf_make_synthetic --out room --frames 60 --width 320 --height 240 --block 10 --seed 1 >/dev/null
  rosrun btrf_relocalization btrf_train --dataset room --split room/train.txt --out room.btrf --trees 3 --pixels 1500 --seed 1 --quiet
  rosrun btrf_relocalization btrf_evaluate --model room.btrf --dataset room --split room/test.txt --json room.json --quiet >/dev/null
  ldd \"\$(rospack find btrf_relocalization)/../../lib/btrf_relocalization/btrf_train\" | grep '$install/lib/libbtrf_forest.so' >/dev/null ||
    { echo 'the installed btrf_train does not link the installed core'; exit 1; }
" >"$work/install_space.log" 2>&1 || { cat "$work/install_space.log"; fail "the install space"; }
/usr/bin/python3 -c "
import json, sys
r = json.load(open('$work/room.json'))
print('catkin_workspace: install space, synthetic room: %.1f %% within 5 cm / 5 deg' % r['pct_5cm_5deg'])
sys.exit(r['pct_5cm_5deg'] < 50)" || fail "the installed tools relocalize fewer than 50 % of the synthetic test frames"
grep -q "/devel/" <(ldd "$install/lib/btrf_relocalization/btrf_train") && fail "the installed btrf_train links the devel space"

step "catkin build"
if ! command -v catkin >/dev/null; then
  . /etc/os-release
  [ "${VERSION_CODENAME:-}" = bullseye ] || fail "catkin-tools is not installed (bash scripts/install_deps.sh)"
  echo "catkin_workspace: Debian 11 has no catkin-tools package: catkin build and catkin test not checked here"
  step "passed (catkin_make and the install space only)"
  [ "$remove_work" = 1 ] && rm -rf "$work"
  exit 0
fi
ws=$work/ws_build
git clone -q "$src" "$ws/src/btrf_relocalization"
# The merged devel layout: devel/include (the generated message headers) lies where catkin_make puts it, so the
# compiler sees the same relative include paths as in step 1 and ccache hits (the linked layout's
# devel/.private/btrf_relocalization/include made every file that includes a message header a miss: 69 hits of 155).
(cd "$ws" && catkin init >/dev/null && catkin config --merge-devel --cmake-args "${cmake_args[@]}" >/dev/null &&
  catkin build --no-status -j"$jobs" >"$work/catkin_build.log" 2>&1) || { tail -40 "$work/catkin_build.log"; fail "catkin build"; }
for t in btrf_train relocalizer_node; do
  [ -x "$ws/devel/lib/btrf_relocalization/$t" ] || fail "catkin build did not build $t"
done
[ ! -e "$ws/devel/lib/btrf_relocalization/btrf_unit_tests" ] || fail "catkin build built btrf_unit_tests"
ccache -s 2>/dev/null | grep -E "^ *Hits:" | head -1 | sed 's/^ */catkin_workspace: ccache /'

step "a gtest suite through catkin's run_tests"
(cd "$ws" && catkin build --no-status -j"$jobs" btrf_relocalization \
  --make-args run_tests_btrf_relocalization_gtest_btrf_ros_unit_tests >"$work/catkin_run_tests.log" 2>&1) ||
  { tail -40 "$work/catkin_run_tests.log"; fail "run_tests_btrf_relocalization_gtest_btrf_ros_unit_tests"; }
xml=$(find "$ws/build/btrf_relocalization/test_results" -name "gtest-btrf_ros_unit_tests.xml" | head -1)
[ -n "$xml" ] || fail "no xunit file of btrf_ros_unit_tests under build/btrf_relocalization/test_results"
/usr/bin/python3 - "$xml" <<'EOF' || fail "btrf_ros_unit_tests under catkin's run_tests"
import sys
import xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
tests, failures, errors = (int(root.get(k, 0)) for k in ("tests", "failures", "errors"))
print("catkin_workspace: run_tests ran btrf_ros_unit_tests: %d tests, %d failures, %d errors" % (tests, failures, errors))
sys.exit(tests == 0 or failures > 0 or errors > 0)
EOF
step "passed"
[ "$remove_work" = 1 ] && rm -rf "$work"
exit 0
