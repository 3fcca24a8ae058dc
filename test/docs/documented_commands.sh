#!/usr/bin/env bash
# Runs every command that README.md and docs/*.md show, as a user types it (ctest: documented_commands).
#   test/docs/documented_commands.sh BUILD_DIR MODEL TOOL_DIR FIXTURE_SCENE DATA_DIR
# Every fenced code block without an info string (or tagged bash/sh) is a block of commands; blocks tagged
# `text` (a synopsis, a tool's output, a layout) or `yaml` are not. Each block runs as one bash script with
# `set -e`, verbatim, in one scratch folder (outside the source tree) that holds what the docs assume:
#   build/ (this build: `source build/devel/setup.bash`), ../shared/data/7scenes-redkitchen (a subset of the
#   shared frames: every 12th frame of each split, the real files), D (that folder: the docs' dataset
#   placeholder), scene.btrf (the rostest fixture model), my_space.bag (a driver + SLAM recording of the fixture
#   scene, unless a document records it), M (the placeholder "each model": off.btrf); ONLY="README.md:41 ..."
#   runs only those blocks (the first line of each);
# the only rewrites are /path/scene.btrf -> MODEL and /tmp/ -> the scratch's tmp/ (nothing of the user's /tmp
# is touched), and HOME is the scratch's home/. Each block gets a ROS master of its own (evaluate_bag.launch
# sets /use_sim_time). The ROS commands are wrapped, still run as written:
#   roslaunch X.launch   in the background until the next roslaunch or the block's end; the ~relocalize service
#                        must come up, then the recording plays in a loop on the driver topics (2 s before
#                        the next command; with learn:=true 7 s, one pass of the recording);
#   roslaunch evaluate_bag.launch   in the foreground; it must end with exit 0 and write its result_json;
#   rosservice call      must answer with a message; calls other than ~relocalize must succeed (one that
#                        answers "nothing learnt yet" is called again every 2 s, up to 30 s); a ~relocalize
#                        without a pose is asked again up to 4 times (the test needs one pose in all);
#   rosbag record        records while the recording plays once (as the driver and SLAM would), then stops;
#   rostopic, rosrun     as written (30 s limit).
# A block of ROS commands without a roslaunch of its own runs against the README's quick-start launch. Blocks
# run elsewhere, verbatim, are skipped here (each named below with the test that runs it): the README's two
# commands (.ci/run) and the catkin workspace block of docs/ros.md (ctest catkin_workspace). Identical blocks
# run once. Fails when a documented command fails, when a block has an unknown tag, or when no ~relocalize
# call answered with a pose.
set -uo pipefail
BUILD=$(realpath "$1")
MODEL=$(realpath "$2")
TOOLS=$(realpath "$3")
SCENE=$(realpath "$4")
DATA=$(realpath -m "$5")
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
[ -f "$MODEL" ] || { echo "documented_commands: no model $MODEL"; exit 1; }
for f in train.txt test.txt train_far.txt test_far.txt; do
  [ -f "$DATA/$f" ] || { echo "documented_commands: FAIL: the shared data is missing: $DATA/$f (../shared/data" \
                           "beside the repository, see README)"; exit 1; }
done
set +u
# shellcheck disable=SC1091
source "$BUILD/devel/setup.bash"
set -u
for tool in roscore roslaunch rosservice rostopic rosnode rosbag rosrun rospack; do
  command -v "$tool" >/dev/null || { echo "documented_commands: $tool is not installed"; exit 1; }
done
# Outside the source tree (roslaunch and rospack would find the scratch folder's build/ link and loop through
# it); removed when the test passes.
WORK=$(realpath "$(mktemp -d "${TMPDIR:-/tmp}/btrf_documented_commands.XXXXXX")")

# The driver + SLAM recording: the fixture scene at 10 Hz, SLAM poses on /tf (map -> odom -> base_link ->
# optical frame), the ground truth as map_gt -> camera_gt.
SLAM_BAG=$WORK/slam_recording.bag
"$TOOLS/slam_bag_writer" --dataset "$SCENE" --out "$SLAM_BAG" --rate 10 --gt-tf >"$WORK/slam_bag_writer.log" 2>&1 ||
  { cat "$WORK/slam_bag_writer.log"; echo "documented_commands: slam_bag_writer failed"; exit 1; }

# Blocks run elsewhere: the first line of the block -> the test or CI stage that runs it verbatim.
declare -A ELSEWHERE=(
  ["bash scripts/demo.sh"]=".ci/run (the README's first command, after its tests)"
  ["bash scripts/run_tests.sh"]=".ci/run (the README's second command)"
  ["mkdir -p ~/ws/src && cd ~/ws/src && git clone /path/to/btrf_relocalization && cd ~/ws"]="ctest catkin_workspace"
)

# The blocks of one document: "START_LINE<TAB>INFO" headers, then the lines, then a line "\x1e" (end of block).
blocks() {
  awk '/^```/ { if (!inside) { inside = 1; info = substr($0, 4); gsub(/[[:space:]]/, "", info);
                                print "\x1d" NR + 1 "\t" info; next }
                inside = 0; print "\x1e"; next }
       inside { print }' "$1"
}

# The scratch folder (see the header): one for all documents, as a user who follows them in one folder.
scratch() {
  local dir=$1
  mkdir -p "$dir/repo" "$dir/tmp" "$dir/home" "$dir/shared/data/7scenes-redkitchen"
  local mirror=$dir/shared/data/7scenes-redkitchen f
  for f in "$DATA"/*.txt; do
    case $(basename "$f") in
      train.txt | test.txt | train_far.txt | test_far.txt) awk 'NR % 12 == 1' "$f" >"$mirror/$(basename "$f")" ;;
      *) ln -s "$f" "$mirror/" ;;
    esac
  done
  sort -u "$mirror"/train.txt "$mirror"/test.txt "$mirror"/train_far.txt "$mirror"/test_far.txt |
    while read -r frame; do ln -sf "$DATA/$frame".* "$mirror/"; done
  ln -s "$BUILD" "$dir/repo/build"
  ln -s ../shared/data/7scenes-redkitchen "$dir/repo/D"
  ln -s "$MODEL" "$dir/repo/scene.btrf"
  ln -s off.btrf "$dir/repo/M"
  grep -q -- "-O my_space.bag" "$ROOT/README.md" "$ROOT"/docs/*.md || ln -s "$SLAM_BAG" "$dir/repo/my_space.bag"
}

# What every block script sources first: the ROS master, the wrappers, the error report.
cat >"$WORK/prelude.sh" <<'EOF'
set +u
export PATH=/usr/bin:/bin:$PATH   # Debian's python3 first, as on a fresh machine (ROS's Python 3 scripts)
source "$BUILD/devel/setup.bash"
export ROS_HOME=$SCRATCH/ros_home ROS_HOSTNAME=localhost ROS_MASTER_URI=http://localhost:$PORT HOME=$SCRATCH/home \
  OMP_WAIT_POLICY=PASSIVE
roscore -p "$PORT" </dev/null >"$LOGS/roscore.log" 2>&1 &
ROSCORE_PID=$!
for _ in $(seq 100); do rosparam list >/dev/null 2>&1 && break; sleep 0.2; done
rosparam list >/dev/null 2>&1 || { echo "FAILED: no ROS master on port $PORT"; cat "$LOGS/roscore.log"; exit 1; }
LAUNCH_PID=""
PLAY_PID=""
NLOG=0
stop_pid() {  # SIGINT, then SIGKILL after 10 s (Debian 11's rosbag play can ignore SIGINT)
  kill -INT "$1" 2>/dev/null || true
  for _ in $(seq 50); do kill -0 "$1" 2>/dev/null || break; sleep 0.2; done
  # Its children too: `rosbag play` is a Python wrapper around /usr/lib/rosbag/play, which the wrapper's SIGKILL
  # would leave playing (in a loop) after the test.
  pkill -9 -P "$1" 2>/dev/null || true
  kill -9 "$1" 2>/dev/null || true
  wait "$1" 2>/dev/null || true
}
stop_play() { [ -z "$PLAY_PID" ] || stop_pid "$PLAY_PID"; PLAY_PID=""; }
stop_launch() { stop_play; [ -z "$LAUNCH_PID" ] || stop_pid "$LAUNCH_PID"; LAUNCH_PID=""; }
trap 'rc=$?; set +e; stop_launch; stop_pid "$ROSCORE_PID"; exit $rc' EXIT
trap 'echo "FAILED (exit $?) at $DOC:$((LINENO + FIRST - 2)): $BASH_COMMAND"' ERR
# Not `rosservice list | grep -q`: with pipefail, grep -q leaving early makes rosservice fail (broken pipe).
has_relocalize() { grep "/relocalize$" <<<"$(command rosservice list 2>/dev/null)" >/dev/null; }
roslaunch() {
  NLOG=$((NLOG + 1))
  local log=$LOGS/roslaunch_$NLOG.log a json=""
  echo "  [roslaunch $*]"
  stop_launch
  if [[ " $* " == *" evaluate_bag.launch "* ]]; then
    timeout 300 roslaunch "$@" </dev/null >"$log" 2>&1 || { tail -30 "$log"; echo "evaluate_bag.launch failed"; return 1; }
    for a in "$@"; do case $a in result_json:=*) json=${a#result_json:=} ;; esac; done
    [ -z "$json" ] || [ -s "$json" ] || { tail -30 "$log"; echo "evaluate_bag.launch wrote no $json"; return 1; }
    return 0
  fi
  command roslaunch "$@" </dev/null >"$log" 2>&1 &
  LAUNCH_PID=$!
  for _ in $(seq 150); do
    has_relocalize && break
    kill -0 "$LAUNCH_PID" 2>/dev/null || break
    sleep 0.2
  done
  has_relocalize || { tail -30 "$log"; echo "no ~relocalize service"; return 1; }
  command rosbag play --loop -q "$SLAM_BAG" </dev/null >"$LOGS/play_$NLOG.log" 2>&1 &
  PLAY_PID=$!
  # A learning node sees the recording once (the robot's walk through the space) before the next command.
  if [[ " $* " == *" learn:=true "* ]]; then sleep 7; else sleep 2; fi
}
rosservice() {
  local out rc=0 try
  out=$(timeout 30 rosservice "$@" </dev/null 2>&1) || rc=$?
  # A learning node on a loaded machine may not have its first forest yet: called again, as a user would.
  for try in $(seq 15); do
    [ $rc -eq 0 ] && grep -q "nothing learnt yet" <<<"$out" || break
    echo "  (nothing learnt yet: calling again in 2 s)"
    sleep 2
    rc=0
    out=$(timeout 30 rosservice "$@" </dev/null 2>&1) || rc=$?
  done
  printf '%s\n' "$out" | head -6 | sed 's/^/  | /'
  [ $rc -eq 0 ] || return $rc
  [ "${1:-}" = call ] || return 0
  grep -q "^message: " <<<"$out" || { echo "no answer with a message"; return 1; }
  if [[ ${2:-} == */relocalize ]]; then
    # Without a pose (no frame in time on a loaded machine, or a frame it could not relocalize): asked again
    # up to 4 times, as a user would; the first answer is the command's.
    for try in 1 2 3 4; do
      grep -q "^success: True" <<<"$out" && break
      echo "  (no pose: asking again)"
      out=$(timeout 30 rosservice "$@" </dev/null 2>&1) || true
      grep "^message: " <<<"$out" | head -1 | sed 's/^/  | /'
    done
    grep -q "^success: True" <<<"$out" && echo "$DOC:$FIRST" >>"$POSED"
  else
    grep -q "^success: True" <<<"$out" || { echo "the call did not succeed"; return 1; }
  fi
  return 0
}
rosbag() {
  [ "${1:-}" = record ] || { command rosbag "$@"; return; }
  local rec out=""
  stop_play
  command rosbag "$@" </dev/null >"$LOGS/record.log" 2>&1 &
  rec=$!
  sleep 2
  command rosbag play -q "$SLAM_BAG" </dev/null >"$LOGS/record_play.log" 2>&1 || { cat "$LOGS/record_play.log"; return 1; }
  sleep 1
  # The recorder itself is a child of the rosbag script: SIGINT to it closes the bag (renames the .active file);
  # the script is stopped only after the recorder has exited.
  local kids k
  kids=$(pgrep -P "$rec" || true)
  for k in $kids; do kill -INT "$k" 2>/dev/null || true; done
  for _ in $(seq 50); do
    alive=0
    for k in $kids; do kill -0 "$k" 2>/dev/null && alive=1; done
    [ $alive -eq 1 ] || break
    sleep 0.2
  done
  stop_pid "$rec"
  while [ $# -gt 0 ]; do [ "$1" = -O ] && out=$2; shift; done
  [ -z "$out" ] || [ -s "$out" ] || { cat "$LOGS/record.log"; echo "rosbag record wrote no $out"; return 1; }
  return 0
}
rostopic() { timeout 30 rostopic "$@" </dev/null; }
rosrun() { timeout 30 rosrun "$@" </dev/null; }
set -eo pipefail
EOF

POSED=$WORK/posed
: >"$POSED"
fail=0
ran=0
skipped=0
declare -A SEEN=()
nblock=0
dir=$WORK/scratch
scratch "$dir"
for doc in "$ROOT/README.md" "$ROOT"/docs/*.md; do
  name=$(basename "$doc" .md)
  first=""
  info=""
  text=""
  while IFS= read -r line; do
    if [[ $line == $'\x1d'* ]]; then
      first=${line#$'\x1d'}
      info=${first#*$'\t'}
      first=${first%%$'\t'*}
      text=""
      continue
    fi
    if [[ $line != $'\x1e' ]]; then
      text+="$line"$'\n'
      continue
    fi
    # A block ends.
    where="${doc#"$ROOT"/}:$first"
    case $info in
      text | yaml) continue ;;
      "" | bash | sh) ;;
      *) echo "FAILED: $where: a code block tagged '$info' (commands: no tag or bash; not run: text, yaml)"; fail=1; continue ;;
    esac
    head_line=${text%%$'\n'*}
    if [ -n "${ELSEWHERE[$head_line]+x}" ]; then
      echo "--- $where: run by ${ELSEWHERE[$head_line]}"
      skipped=$((skipped + 1))
      continue
    fi
    key=$(printf '%s' "$text" | md5sum | cut -d' ' -f1)
    if [ -n "${SEEN[$key]+x}" ]; then
      echo "--- $where: the same as ${SEEN[$key]} (ran there)"
      continue
    fi
    SEEN[$key]=$where
    [ -z "${ONLY:-}" ] || [[ " $ONLY " == *" $where "* ]] || continue   # ONLY="docs/ros.md:487 ...": these blocks
    nblock=$((nblock + 1))
    logs=$WORK/logs/${name}_$first
    mkdir -p "$logs"
    script=$logs/block.sh
    # A block of ROS commands without a roslaunch of its own runs against the README's quick-start launch.
    launch=""
    if ! grep -q "roslaunch" <<<"$text" && grep -qE "^(rosservice|rostopic|rosrun dynamic_reconfigure)" <<<"$text"; then
      launch="; roslaunch btrf_relocalization relocalizer.launch model:=$MODEL camera:=/camera"
    fi
    { echo "source '$WORK/prelude.sh'$launch"
      printf '%s' "$text" | sed -e "s#/tmp/#$dir/tmp/#g" -e "s#/path/scene\.btrf#$MODEL#g"   # /tmp/ first: MODEL may be under /tmp
      echo "echo '  [block done]'"
    } >"$script"
    echo "--- $where"
    printf '%s' "$text" | sed 's/^/  $ /'
    start=$(date +%s)
    port=$((12000 + RANDOM % 8000))
    (cd "$dir/repo" && BUILD=$BUILD SCRATCH=$dir LOGS=$logs PORT=$port \
      SLAM_BAG=$SLAM_BAG POSED=$POSED DOC=${doc#"$ROOT"/} FIRST=$first \
      timeout 900 bash "$script") </dev/null >"$logs/out.log" 2>&1
    rc=$?
    sed 's/^/  /' "$logs/out.log" | tail -40
    # Whatever the block left running (its nodes log under the scratch's ros_home, rosbag play reads a bag of
    # WORK; the block's own script has ended): stopped before the next.
    if pgrep -f -- "$WORK/" >/dev/null; then
      pkill -INT -f -- "$WORK/"; sleep 2; pkill -9 -f -- "$WORK/"
      echo "  (stopped what the block left running)"
    fi
    if [ $rc -ne 0 ]; then
      echo "FAILED (exit $rc): $where ($(($(date +%s) - start)) s; logs in $logs)"
      fail=1
    else
      echo "passed: $where ($(($(date +%s) - start)) s)"
    fi
    ran=$((ran + 1))
  done < <(blocks "$doc")
done
posed=$(wc -l <"$POSED")
[ $ran -ge 10 ] || { echo "documented_commands: only $ran blocks found"; fail=1; }
[ "$posed" -gt 0 ] || { echo "FAILED: no ~relocalize call answered with a pose"; fail=1; }
echo "documented_commands: $ran blocks run ($posed ~relocalize calls answered with a pose), $skipped run elsewhere"
if [ $fail -eq 0 ]; then echo "documented_commands: passed"; rm -rf "$WORK"; else echo "documented_commands: logs in $WORK"; fi
exit $fail
