#!/usr/bin/env bash
# tf_rate: README's quick start, relocalizer.launch on its defaults (tf on: map -> odom, lazy subscription), takes
# every frame of a 30 Hz replay as it does with tf off: a frame's cost does not depend on tf. Three replays of the
# same bag (rosbag play --clock, /use_sim_time true) count the ~result messages:
#   tf off (publish_tf:=false), tf on with no odometry in tf (the default odom_frame, which nobody publishes), tf on
#   with odom_frame empty (map -> camera published), and tf on beside a simulated odometry (odom -> camera at every
#   image stamp, tf_rate.py odom).
# Each tf-on replay must give no fewer results than the tf-off replay less 10 % of the frames, and the tf-off replay
# at least half of them (before 2026-12-25 the default odom_frame cost 0.1 s a frame in a tf wait: 7.5 Hz, a
# third of the frames at 30 Hz). The figures are printed.
# usage: tf_rate.sh TOOL_DIR MODEL SCENE_DIR WORK_DIR [RATE_HZ [SPLIT]]
#   SPLIT: the frames replayed, a split file of SCENE_DIR (default test.txt), or "all" (train.txt and test.txt)
set -euo pipefail
tools=$1
model=$2
scene=$3
work=$4
rate=${5:-30}
split=${6:-test.txt}
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"
# shellcheck source=test/ros/sim_master.sh
source "$here/sim_master.sh"
start_sim_master "$tools" "$work" 12800
export OMP_WAIT_POLICY=PASSIVE
fail() { echo "tf_rate: FAIL: $*"; exit 1; }
if [ "$split" = all ]; then
  sort "$scene/train.txt" "$scene/test.txt" >"$work/all.txt"
  split_file=$work/all.txt
else
  split_file=$scene/$split
fi
"$tools/btrf_dataset_to_bag" --dataset "$scene" --split "$split_file" --out "$work/replay.bag" --rate "$rate" \
  --model "$model" --force >"$work/bag.log"
frames=$(grep -c . "$split_file" || true)

# replay NAME [launch args...]: relocalizer.launch as the README starts it, the bag played once it is ready.
replay() {
  local name=$1
  shift
  roslaunch -p "$port" btrf_relocalization relocalizer.launch model:="$model" camera:=/camera "$@" \
    >"$work/$name.launch.log" 2>&1 &
  local launch=$!
  pids+=($launch)
  local odom_pid=""
  if [ "$name" = odom ]; then
    "$here/tf_rate.py" odom "$work/replay.bag" >"$work/odom.log" 2>&1 &
    odom_pid=$!
    pids+=($odom_pid)
  fi
  "$here/tf_rate.py" count /relocalizer/result "$work/$name.count" >"$work/$name.count.log" 2>&1 &
  local counter=$!
  pids+=($counter)
  # The counter subscribes to ~result: with lazy_subscribe and tf off the cameras are subscribed only then.
  rostopic echo -n 1 /relocalizer/ready 2>/dev/null | grep -q "data: True" || true
  for _ in $(seq 600); do
    rostopic echo -n 1 /relocalizer/ready 2>/dev/null | grep -q "data: True" && break
    sleep 0.2
  done
  sleep 1
  rosbag play --clock --hz=1000 -q -d 1 "$work/replay.bag" >"$work/$name.play.log" 2>&1
  sleep 2
  kill -INT "$counter"
  wait "$counter" || true
  [ -n "$odom_pid" ] && { kill "$odom_pid" 2>/dev/null || true; wait "$odom_pid" 2>/dev/null || true; }
  kill -INT "$launch"
  wait "$launch" || true
  [ -f "$work/$name.count" ] || fail "$name: no count written ($work/$name.count.log)"
}

replay off publish_tf:=false
replay no_odom
replay map_camera odom_frame:=none
replay odom
read -r off_n off_ok <"$work/off.count"
read -r none_n none_ok <"$work/no_odom.count"
read -r direct_n direct_ok <"$work/map_camera.count"
read -r odom_n odom_ok <"$work/odom.count"
echo "tf_rate: $frames frames at $rate Hz through relocalizer.launch: tf off $off_n results ($off_ok poses), tf on" \
     "without odometry $none_n ($none_ok), tf on with odom_frame empty (map -> camera) $direct_n ($direct_ok), tf on" \
     "beside odometry $odom_n ($odom_ok)"
# Each launch says which tf it publishes; beside odometry, map -> odom must have been updated.
grep -q "tf map -> camera" "$work/map_camera.launch.log" || fail "odom_frame:=none did not publish map -> camera"
grep -q "tf map -> odom" "$work/no_odom.launch.log" || fail "the default is not map -> odom"
[ -s "$work/odom.log" ] && { cat "$work/odom.log"; fail "the simulated odometry failed"; }
not_updated=$(grep -c "map -> odom not updated" "$work/odom.launch.log" || true)
echo "tf_rate: beside odometry, 'map -> odom not updated' warnings: $not_updated"
[ "$not_updated" -eq 0 ] || fail "beside odometry, map -> odom was not updated (see $work/odom.launch.log)"
[ "$off_n" -ge $((frames / 2)) ] || fail "tf off: $off_n results of $frames frames (the machine is too busy?)"
for pair in "no_odom:$none_n" "map_camera:$direct_n" "odom:$odom_n"; do
  name=${pair%%:*}
  n=${pair##*:}
  [ "$n" -ge $((off_n - frames / 10)) ] || fail "$name: $n results of $frames frames, against $off_n with tf off"
done
[ "$odom_ok" -ge $((odom_n / 2)) ] || fail "odom: only $odom_ok of $odom_n results have a pose (the odometry gate?)"
echo "tf_rate: passed"
