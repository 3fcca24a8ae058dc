#!/usr/bin/env bash
# Sets everything up and runs the main job on the embedded default scene:
#  1. generates the synthetic room (640x480, 200 frames) and trains a forest on its training frames;
#  2. relocalizes its test frames offline and prints the accuracy table (btrf_evaluate, N_max sweep);
#  3. writes the test frames into a rosbag at 30 Hz, replays it through the ROS nodelet
#     (evaluate_bag.launch) and prints the same table with the latency and the frames dropped.
# Outputs go to out/demo/ (scene, model, bag, CSV, JSON, plots). A few minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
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

echo "== ROS: bag replay at 30 Hz through the relocalizer nodelet (evaluate_bag.launch)"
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
  bag:="$PWD/$OUT/test.bag" result_json:="$PWD/$OUT/bag_results.json" result_csv:="$PWD/$OUT/bag_results.csv" \
  plot:="$PWD/$OUT/plots/bag_trajectory.png" >"$OUT/roslaunch.log" 2>&1 || {
  tail -20 "$OUT/roslaunch.log"
  exit 1
}
grep -A9 "within 5 cm" "$OUT/roslaunch.log" || cat "$OUT/bag_results.json"
echo "demo: results in $OUT (results.json, bag_results.json, *.csv, plots/*.png, roslaunch.log)"
