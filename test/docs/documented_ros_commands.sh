#!/usr/bin/env bash
# Runs the ROS commands of README.md as a user types them: every `roslaunch ...` of a code block is started
# (the model placeholder /path/scene.btrf or scene.btrf replaced by the fixture model), then the
# `rosservice call ...` and `rostopic pub ...` lines that follow it in the README run verbatim against it, and
# each must succeed (rosservice: an answer with a message; rostopic pub: exit 0). Fails when a documented
# command breaks: a tool or message package missing, a launch file or argument renamed, a type that does not
# load.
# With BAG (frames of the model's scene on the driver topics the launch files expect), the bag plays in a loop
# while each launch runs, and at least one ~relocalize call must answer with a pose.
#   test/docs/documented_ros_commands.sh BUILD_DIR MODEL [BAG]
set -uo pipefail
BUILD=$(realpath "$1")
MODEL=$(realpath "$2")
BAG=${3:+$(realpath "$3")}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
README="$ROOT/README.md"
[ -f "$MODEL" ] || { echo "documented_ros_commands: no model $MODEL"; exit 1; }
# shellcheck disable=SC1091
set +u
source "$BUILD/devel/setup.bash"
set -u
export ROS_HOME="$BUILD/ros_home_docs" ROS_HOSTNAME=localhost OMP_WAIT_POLICY=PASSIVE
PORT=$((11500 + RANDOM % 400))
export ROS_MASTER_URI="http://localhost:$PORT"
for tool in roslaunch rosservice rostopic rosnode rosbag rosrun rospack; do
  command -v "$tool" >/dev/null || { echo "documented_ros_commands: $tool is not installed"; exit 1; }
done

# The command lines of the README's code blocks (continuations joined, comments dropped).
commands() {
  awk '/^```/ { inside = !inside; next }
       inside { line = $0; sub(/[[:space:]]+#.*$/, "", line); if (line ~ /^#/) next;
                if (pending != "") { line = pending " " line; pending = "" }
                if (line ~ /\\[[:space:]]*$/) { sub(/\\[[:space:]]*$/, "", line); pending = line; next }
                if (line ~ /^(roslaunch|rosservice|rostopic) /) print line }' "$README"
}

fail=0
launch_pid=""
play_pid=""
stop_pid() {  # SIGINT, then SIGKILL after 10 s (Debian 11's rosbag play can ignore SIGINT)
  kill -INT "$1" 2>/dev/null
  for _ in $(seq 50); do kill -0 "$1" 2>/dev/null || break; sleep 0.2; done
  kill -9 "$1" 2>/dev/null
  wait "$1" 2>/dev/null
}
stop_launch() {
  [ -n "$play_pid" ] && { stop_pid "$play_pid"; play_pid=""; }
  [ -n "$launch_pid" ] || return 0
  stop_pid "$launch_pid"
  launch_pid=""
}
trap 'stop_launch; pkill -f "rosmaster.*$PORT" 2>/dev/null' EXIT

ran=0
posed=0
while IFS= read -r line; do
  case "$line" in
    roslaunch*)
      stop_launch
      cmd=${line//\/path\/scene.btrf/$MODEL}
      cmd=${cmd//model:=scene.btrf/model:=$MODEL}
      echo "=== $cmd"
      bash -c "exec $cmd" </dev/null >"$BUILD/documented_roslaunch.log" 2>&1 &
      launch_pid=$!
      ok=0
      for _ in $(seq 100); do
        rosservice list 2>/dev/null | grep -q "/relocalize$" && { ok=1; break; }
        kill -0 "$launch_pid" 2>/dev/null || break
        sleep 0.2
      done
      if [ $ok -eq 0 ]; then
        echo "FAILED: no ~relocalize service after: $line"; tail -20 "$BUILD/documented_roslaunch.log"; fail=1
      elif [ -n "$BAG" ]; then
        rosbag play --loop -q "$BAG" </dev/null >"$BUILD/documented_rosbag.log" 2>&1 &
        play_pid=$!
        sleep 2
      fi
      ;;
    *)
      echo "=== $line"
      out=$(timeout 30 bash -c "$line" </dev/null 2>&1); rc=$?
      echo "$out" | head -5
      if [ $rc -ne 0 ]; then echo "FAILED (exit $rc): $line"; fail=1
      elif [[ $line == rosservice* ]] && ! grep -q "^message: " <<<"$out"; then echo "FAILED (no answer): $line"; fail=1
      fi
      grep -q "^success: True" <<<"$out" && posed=$((posed + 1))
      ;;
  esac
  ran=$((ran + 1))
done < <(commands)
stop_launch
[ $ran -ge 4 ] || { echo "documented_ros_commands: only $ran commands found in $README"; fail=1; }
if [ -n "$BAG" ] && [ $posed -eq 0 ]; then echo "FAILED: no ~relocalize call answered with a pose"; fail=1; fi
if [ $fail -eq 0 ]; then echo "documented_ros_commands: $ran commands passed ($posed answered with a pose)"; fi
exit $fail
