#!/usr/bin/env bash
# Live learning measured as docs/learning.md measures it: a driver + SLAM recording of a shared scene in time order
# (test/ros/slam_bag_writer: SLAM poses on tf except over the frames of LOST, the ground truth at every image),
# replayed through `evaluate_bag.launch learn:=true` with no model and no structure, at RATE.
# usage: scripts/live_eval.sh SCENE RATE NAME [PARAM=VALUE ...]
#   SCENE  redkitchen (../shared/data/7scenes-redkitchen, lost over test.txt), tum (tum-fr1-rpy, lost over test.txt:
#          every fifth frame) or tum_far (lost over test_far.txt: the last 40 %, where SLAM never went)
#   RATE   the bag's play rate (1.0: its own frame rate)
#   NAME   out/live/SCENE_NAME.json (and .log); PARAM=VALUE: relocalizer parameters over config/relocalizer.yaml
# SAVE=PATH: once the recording is evaluated, ~save_model PATH writes the live model (then the launch ends).
# The bags are written once (out/live/SCENE.bag). Prints one markdown row: lost frames evaluated, within 5 cm / 5 deg
# (of the evaluated, and of all lost), 2 cm / 2 deg, median, wrong accepted, inside the 95 % ellipsoid, and the
# nodelet manager's peak resident memory.
set -euo pipefail
cd "$(dirname "$0")/.."
scene=$1 rate=$2 name=$3
shift 3
lost=test.txt
intrinsics=()
case $scene in
  redkitchen) data=$(cd ../shared/data/7scenes-redkitchen && pwd) ;;
  # The TUM scene's colour intrinsics (its README) in the bag's camera_info.
  tum | tum_far) data=$(cd ../shared/data/tum-fr1-rpy && pwd); intrinsics=(--fx 517.3 --fy 516.5 --cx 318.6 --cy 255.3)
    [ "$scene" = tum_far ] && lost=test_far.txt ;;
  # Cross-validation recordings (training frames only, to choose the learning defaults): redkitchen train.txt
  # with tracking lost over the second half of each 50-frame block; the TUM scene's train_far.txt, lost over its
  # last 40 %.
  cv_redkitchen) data=$(cd ../shared/data/7scenes-redkitchen && pwd); split=train.txt ;;
  cv_tum) data=$(cd ../shared/data/tum-fr1-rpy && pwd); split=train_far.txt
    intrinsics=(--fx 517.3 --fy 516.5 --cx 318.6 --cy 255.3) ;;
  *) echo "live_eval: SCENE must be redkitchen, tum, tum_far, cv_redkitchen or cv_tum" >&2; exit 2 ;;
esac
[ -f "$data/test.txt" ] || { echo "live_eval: no $data/test.txt (../shared/data beside the repository)" >&2; exit 1; }
tools=build/devel/lib/btrf_relocalization
out=out/live
mkdir -p "$out"
bag=$out/$scene.bag
split_flags=()
if [ -n "${split:-}" ]; then
  lost_file=$PWD/$out/${scene}_lost.txt
  /usr/bin/python3 - "$data/$split" "$lost_file" "$scene" <<'PY'
import sys
names = [l.strip() for l in open(sys.argv[1]) if l.strip()]
if sys.argv[3] == "cv_redkitchen":  # the second half of each 50-frame block
    lost = [n for i, n in enumerate(names) if i % 50 >= 25]
else:  # the last 40 %
    lost = names[int(0.6 * len(names)):]
open(sys.argv[2], "w").write("\n".join(lost) + "\n")
PY
  split_flags=(--split "$data/$split")
else
  lost_file=$data/$lost
fi
[ -f "$bag" ] || "$tools/slam_bag_writer" --dataset "$data" --lost "$lost_file" --out "$bag" --gt-tf "${intrinsics[@]}" \
  "${split_flags[@]}"
config=$out/${scene}_$name.yaml
cp config/relocalizer.yaml "$config"
for kv in "$@"; do echo "${kv%%=*}: ${kv#*=}" >> "$config"; done
export ROS_HOME=$PWD/$out/ros_home ROS_HOSTNAME=localhost OMP_WAIT_POLICY=PASSIVE
port=$((12400 + RANDOM % 400))
export ROS_MASTER_URI=http://localhost:$port
json=$PWD/$out/${scene}_$name.json
rm -f "$json"
set +u  # the ROS setup scripts read unset variables
# shellcheck disable=SC1091
source build/devel/setup.bash
set -u
timeout 900 roslaunch -p "$port" btrf_relocalization evaluate_bag.launch learn:=true bag:="$PWD/$bag" \
  result_json:="$json" result_csv:="${json%.json}.csv" rate:="$rate" config:="$PWD/$config" \
  required:="$([ -n "${SAVE:-}" ] && echo false || echo true)" > "$out/${scene}_$name.log" 2>&1 &
launch=$!
if [ -n "${SAVE:-}" ]; then
  ( while [ ! -f "$json" ] && kill -0 "$launch" 2>/dev/null; do sleep 0.5; done
    rosservice call /relocalizer/save_model "path: '$SAVE'" >> "$out/${scene}_$name.log" 2>&1 || true
    kill -INT "$launch" 2>/dev/null || true ) &
fi
# The peak resident memory of the nodelet manager (the relocalizer and its learner), from /proc while it runs.
peak_kb=0
while kill -0 "$launch" 2>/dev/null; do
  pid=$(pgrep -f "nodelet manager __name:=relocalizer_manager" | head -1 || true)
  if [ -n "$pid" ]; then
    hwm=$(awk '/VmHWM/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
    [ "${hwm:-0}" -gt "$peak_kb" ] && peak_kb=$hwm
  fi
  sleep 0.5
done
wait "$launch" || true
pkill -f "rosmaster.*$port" 2>/dev/null || true
[ -f "$json" ] || { echo "live_eval: no result (see $out/${scene}_$name.log)" >&2; tail -20 "$out/${scene}_$name.log" >&2; exit 1; }
/usr/bin/python3 - "$json" "$scene" "$rate" "$name" "$peak_kb" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
ev, lost = r["frames_lost_evaluated"], r["frames_lost"]
print("| %s | %s | %s | %d of %d (%.1f %%) | %.1f %% (%.1f %% of all) | %.1f %% | %.2f | %d | %.1f %% | %.2f GB |" % (
    sys.argv[2], sys.argv[3], sys.argv[4], ev, lost, 100.0 * ev / max(1, lost), r["pct_5cm_5deg_lost"],
    r["pct_5cm_5deg_lost"] * ev / max(1, lost), r["pct_2cm_2deg_lost"], r["median_translation_cm_lost"],
    r["wrong_accepted_lost"], r.get("inside_95_pct_lost", -1), int(sys.argv[5]) / 1e6))
PY
