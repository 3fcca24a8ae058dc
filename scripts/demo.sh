#!/usr/bin/env bash
# Sets everything up and runs the main job on the embedded default scene:
#  1. generates the synthetic room (640x480, 200 frames) and trains a forest on its training frames;
#  2. relocalizes its test frames offline and prints the accuracy table (btrf_evaluate, N_max sweep);
#  3. writes the test frames into a rosbag at 30 Hz, replays it at half its rate (15 Hz: a 640x480 frame takes the
#     node about 40 ms on 2 cores, and a frame that arrives while it is busy is dropped, never queued) through the
#     ROS nodelet (evaluate_bag.launch, which plays the bag once the node says it is ready) and prints the same
#     table with the latency and the frames dropped; fails unless 90 of the 100 frames got a result and 80 % are
#     within 5 cm / 5 deg.
# Outputs go to out/demo/ (scene, model, bag, CSV, JSON, plots). A few minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
t_start=$(date +%s)
bash scripts/install_deps.sh
t_installed=$(date +%s)
bash scripts/build.sh --no-tests  # what the demo runs; bash scripts/run_tests.sh builds the tests too
t_built=$(date +%s)
BIN=build/devel/lib/btrf_relocalization
OUT=out/demo
mkdir -p "$OUT"
if [ ! -f "$OUT/scene/test.txt" ]; then
  rm -rf "$OUT/scene"
  "$BIN/btrf_make_synthetic" --out "$OUT/scene" --seed 1
fi
"$BIN/btrf_train" --dataset "$OUT/scene" --split "$OUT/scene/train.txt" --out "$OUT/synthetic.btrf" --force
echo "== offline evaluation (btrf_evaluate)"
"$BIN/btrf_evaluate" --model "$OUT/synthetic.btrf" --dataset "$OUT/scene" --split "$OUT/scene/test.txt" \
  --sweep 1,2,4,8,16 --csv "$OUT/results.csv" --json "$OUT/results.json" --plots "$OUT/plots"

echo "== ROS: the 30 Hz bag replayed at 15 Hz through the relocalizer nodelet (evaluate_bag.launch)"
"$BIN/btrf_dataset_to_bag" --dataset "$OUT/scene" --split "$OUT/scene/test.txt" --out "$OUT/test.bag" --rate 30 --force
set +u
# shellcheck disable=SC1091
source build/devel/setup.bash
set -u
export ROS_HOME="$PWD/build/ros_home"
PORT=11391  # a master of its own, beside any running roscore
export ROS_MASTER_URI="http://localhost:$PORT"
export ROS_HOSTNAME=${ROS_HOSTNAME:-localhost}  # no dependence on the machine's hostname resolving
roslaunch -p "$PORT" btrf_relocalization evaluate_bag.launch model:="$PWD/$OUT/synthetic.btrf" \
  bag:="$PWD/$OUT/test.bag" rate:=0.5 result_json:="$PWD/$OUT/bag_results.json" result_csv:="$PWD/$OUT/bag_results.csv" \
  plot:="$PWD/$OUT/plots/bag_trajectory.png" >"$OUT/roslaunch.log" 2>&1 || {
  tail -20 "$OUT/roslaunch.log"
  exit 1
}
{ grep -A12 "within 5 cm" "$OUT/roslaunch.log" | grep -v "REQUIRED process"; } || cat "$OUT/bag_results.json"
# The replay must have evaluated the frames (a node that was not ready, or too slow, evaluates few or none).
python3 - "$OUT/bag_results.json" <<'PY' || { tail -20 "$OUT/roslaunch.log"; exit 1; }
import json, sys
try:
    r = json.load(open(sys.argv[1]))
except (OSError, ValueError) as e:
    sys.exit("demo: FAIL: the replay wrote no summary (%s): see out/demo/roslaunch.log" % e)
got, of, pct = r["frames"], r["frames_ground_truth"], r["pct_5cm_5deg"]
print("demo: the replay relocalized %d of %d frames, %.1f %% within 5 cm / 5 deg" % (got, of, pct))
if got < 0.9 * of or pct < 80.0:
    sys.exit("demo: FAIL: expected at least 90 %% of the frames relocalized and 80 %% within 5 cm / 5 deg "
             "(got %d of %d, %.1f %%): see out/demo/roslaunch.log" % (got, of, pct))
PY
t_end=$(date +%s)
echo "demo: results in $OUT (results.json, bag_results.json, *.csv, plots/*.png, roslaunch.log)"
echo "demo: $((t_end - t_start)) s in all: installing $((t_installed - t_start)) s, building $((t_built - t_installed)) s," \
  "running $((t_end - t_built)) s"
