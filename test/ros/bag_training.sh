#!/usr/bin/env bash
# bag_training: a model from a driver + SLAM recording is as good as one from the dataset folder.
#   1. test/ros/slam_bag_writer writes the shared redkitchen frames 0-499 in time order as a driver and a SLAM
#      stack would have recorded them (rgb8 colour, 16UC1 depth 4 ms later, camera_info, odom -> base_link at
#      50 Hz off the image clock, map -> odom at 10 Hz, static base_link -> optical frame), with tracking lost
#      (no tf) over every test.txt block;
#   2. btrf_bag_to_dataset writes what it can pose: only train.txt frames, each pose within 10 mm / 0.5 deg of
#      the ground truth (interpolated at the image stamp from samples off it);
#   3. docs/slam.md's `btrf_train --bag` command (defaults: 5 trees, every image with a pose) on the bag, and
#      btrf_train --dataset on the same keyframes of the dataset folder, same seed, both evaluated on test.txt:
#      within 1 point of each other (5 cm / 5 deg);
#      The bag-trained model carries the pose calibration of btrf_train's cross-validation (its default): on test.txt
#      85-99 % of its poses lie inside their 95 % ellipsoid and the median position NEES is within [1.2, 4.7]
#      (a chi-square of 3 degrees of freedom: 2.37); the folder-trained one skips the cross-validation;
#   4. btrf_evaluate reads the written folder as any dataset; docs/slam.md's btrf_bag_to_dataset, btrf_evaluate and
#      btrf_export_map commands run verbatim on the bag and model.
# usage: bag_training.sh TOOL_DIR DATA_DIR WORK_DIR
set -euo pipefail
tools=$1
data=$2
work=$3
here=$(cd "$(dirname "$0")" && pwd)
if [ ! -f "$data/train.txt" ] || [ ! -f "$data/test.txt" ]; then
  echo "bag_training: FAIL: the shared data is missing: $data/train.txt and test.txt (../shared/data beside the" \
       "repository, see README)" >&2
  exit 1
fi
rm -rf "$work"
mkdir -p "$work"
trap 'rm -f "$work/slam.bag"' EXIT   # 770 MB

"$tools/slam_bag_writer" --dataset "$data" --lost "$data/test.txt" --out "$work/slam.bag"
"$tools/btrf_bag_to_dataset" --bag "$work/slam.bag" --out "$work/from_bag" --keyframe-distance 0 --keyframe-angle 0
python3 "$here/compare_poses.py" --written "$work/from_bag" --dataset "$data" --allowed "$data/train.txt" \
  --kept "$work/kept.txt" --min-frames 240 --max-mm 10 --max-deg 0.5

# The command of docs/slam.md, verbatim (defaults: 5 trees, every image with a pose), with the test's paths and the
# keyframes also written as a folder; then the offline training on the same frames of the dataset folder.
doc_line=$(grep -m1 '^btrf_train --bag my_space.bag --out my_space.btrf$' "$here/../../docs/slam.md") || {
  echo "bag_training: FAIL: docs/slam.md no longer shows 'btrf_train --bag my_space.bag --out my_space.btrf'" >&2
  exit 1
}
grep -q -x -F "$doc_line" "$here/../../README.md" || {
  echo "bag_training: FAIL: README.md no longer shows '$doc_line' (as docs/slam.md does)" >&2
  exit 1
}
cmd=${doc_line//my_space.bag/$work/slam.bag}
cmd=${cmd//my_space.btrf/$work/bag.btrf}
# As a user runs it: after sourcing the devel space's setup (its env hook puts the tools on PATH).
( cd "$work" && bash -c "source '$tools/../../setup.bash' && $cmd --seed 1 --write-dataset $work/keyframes" ) \
  2> "$work/bag_train.log"
grep -A10 "(map frame" "$work/bag_train.log"
grep -q "keyframes kept" "$work/bag_train.log" || { echo "bag_training: FAIL: no summary"; cat "$work/bag_train.log"; exit 1; }
python3 "$here/compare_poses.py" --written "$work/keyframes" --dataset "$data" --allowed "$data/train.txt" \
  --kept "$work/keyframes.txt" --min-frames 240 --max-mm 10 --max-deg 0.5
# --register-depth none: the bag gives the depth as a driver's depth_registered topic would, read at the colour pixel;
# the folder model reads the same depth the same way (by default btrf_train would register it: 7-Scenes' is raw).
"$tools/btrf_train" --dataset "$data" --split "$work/keyframes.txt" --out "$work/folder.btrf" --seed 1 --quiet \
  --register-depth none \
  --calibration-folds 0
for m in bag folder; do
  "$tools/btrf_evaluate" --model "$work/$m.btrf" --dataset "$data" --split "$data/test.txt" --json "$work/$m.json" \
    --quiet
done
# The other tool commands of docs/slam.md's code blocks, verbatim (comments dropped), on the model and bag above.
awk '/^```/ { inside = !inside; next } inside && /^btrf_(bag_to_dataset|evaluate|export_map) / {
       sub(/[[:space:]]+#.*$/, ""); print }' "$here/../../docs/slam.md" > "$work/doc_commands.txt"
[ "$(wc -l < "$work/doc_commands.txt")" -ge 3 ] || {
  echo "bag_training: FAIL: docs/slam.md lost its btrf_bag_to_dataset / btrf_evaluate / btrf_export_map commands"
  cat "$work/doc_commands.txt"; exit 1; }
while IFS= read -r line; do
  echo "bag_training: docs/slam.md: $line"
  line=${line//my_space.bag/$work/slam.bag}
  line=${line//my_space.btrf/$work/bag.btrf}
  ( cd "$work" && bash -c "source '$tools/../../setup.bash' && $line" ) > "$work/doc_command.log" 2>&1 || {
    echo "bag_training: FAIL: the documented command failed: $line"; tail -20 "$work/doc_command.log"; exit 1; }
done < "$work/doc_commands.txt"
[ -f "$work/my_space.pcd" ] && [ -f "$work/my_space_frames/timestamps.txt" ] || {
  echo "bag_training: FAIL: the documented commands did not write my_space.pcd and my_space_frames/"; exit 1; }

head -n 20 "$work/kept.txt" > "$work/kept_20.txt"
"$tools/btrf_evaluate" --model "$work/folder.btrf" --dataset "$work/from_bag" --split "$work/kept_20.txt" \
  --json "$work/on_written_folder.json" --quiet

python3 - "$work" <<'PY'
import json, sys
w = sys.argv[1]
bag, folder, own = (json.load(open("%s/%s.json" % (w, n))) for n in ("bag", "folder", "on_written_folder"))
print("bag_training: test.txt within 5 cm / 5 deg: bag-trained %.1f %%, folder-trained %.1f %% (median %.2f / %.2f cm);"
      " folder model on 20 frames of the written folder: %.1f %%"
      % (bag["pct_5cm_5deg"], folder["pct_5cm_5deg"], bag["median_translation_cm"], folder["median_translation_cm"],
         own["pct_5cm_5deg"]))
failures = []
if bag["frames"] != 250 or folder["frames"] != 250:
    failures.append("expected 250 test frames, got %d and %d" % (bag["frames"], folder["frames"]))
if abs(bag["pct_5cm_5deg"] - folder["pct_5cm_5deg"]) > 1.0:
    failures.append("bag-trained and folder-trained differ by more than 1 point")
if folder["pct_5cm_5deg"] < 85.0:
    failures.append("folder-trained model below 85 %: the comparison means nothing")
print("bag_training: bag-trained model's covariance on test.txt: %.1f %% inside the 95 %% ellipsoid, median position"
      " NEES %.2f, median NEES %.2f" % (bag["inside_95_pct"], bag["median_position_nees"], bag["median_nees"]))
if not 85.0 <= bag["inside_95_pct"] <= 99.0 or not 1.2 <= bag["median_position_nees"] <= 4.7:
    failures.append("the calibrated covariance is off: %.1f %% inside the 95 %% ellipsoid (85-99 wanted), median "
                    "position NEES %.2f ([1.2, 4.7] wanted)" % (bag["inside_95_pct"], bag["median_position_nees"]))
if own["frames"] != 20 or own["pct_5cm_5deg"] < 90.0:
    failures.append("btrf_evaluate on the written folder: %d frames, %.1f %%" % (own["frames"], own["pct_5cm_5deg"]))
for f in failures:
    print("bag_training: FAIL: " + f)
sys.exit(1 if failures else 0)
PY
