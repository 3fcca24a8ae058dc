#!/usr/bin/env bash
# learn_bag: docs/learning.md's `evaluate_bag.launch learn:=true` command, verbatim, on a driver + SLAM recording
# of the shared redkitchen frames 0-499 in time order (test/ros/slam_bag_writer: SLAM poses on /tf over the
# train.txt blocks, none over the test.txt blocks; ground truth map_gt -> camera_gt at every image). No model and
# no structure: the node trains its first forest from the first keyframes and retrains it in the background.
# Checks: the lost-frame keys of the result JSON and their counts; most lost frames relocalized and floors on
# their accuracy and wrong poses (docs/learning.md has the figures and the offline references); the first forest
# adopted within 5 s of the first keyframe.
# usage: learn_bag.sh TOOL_DIR DATA_DIR WORK_DIR
set -euo pipefail
tools=$1
data=$2
work=$3
here=$(cd "$(dirname "$0")" && pwd)
if [ ! -f "$data/train.txt" ] || [ ! -f "$data/test.txt" ]; then
  echo "learn_bag: FAIL: the shared data is missing: $data/train.txt and test.txt (../shared/data beside the" \
       "repository, see README)" >&2
  exit 1
fi
rm -rf "$work"
mkdir -p "$work"
export ROS_HOME="$work/ros_home" ROS_HOSTNAME=localhost OMP_WAIT_POLICY=PASSIVE
port=$((12000 + RANDOM % 400))
export ROS_MASTER_URI="http://localhost:$port"
trap 'rm -f "$work/my_space.bag"; pkill -f "rosmaster.*$port" 2>/dev/null || true' EXIT   # 770 MB

"$tools/slam_bag_writer" --dataset "$data" --lost "$data/test.txt" --out "$work/my_space.bag" --gt-tf

doc_line=$(grep -m1 '^roslaunch btrf_relocalization evaluate_bag.launch learn:=true ' "$here/../../docs/learning.md") || {
  echo "learn_bag: FAIL: docs/learning.md no longer shows 'roslaunch btrf_relocalization evaluate_bag.launch learn:=true ...'"
  exit 1
}
echo "learn_bag: docs/learning.md: $doc_line"
# As a user runs it: in the bag's folder (relative paths), after sourcing the devel space's setup.
( cd "$work" && timeout 300 bash -c "source '$tools/../../setup.bash' && $doc_line -p $port" ) > "$work/launch.log" 2>&1 || {
  echo "learn_bag: FAIL: the documented command failed"; tail -40 "$work/launch.log"; exit 1; }
json=$(sed -n 's/.*result_json:=\([^ ]*\).*/\1/p' <<<"$doc_line")
[ -f "$work/$json" ] || { echo "learn_bag: FAIL: no $json"; tail -40 "$work/launch.log"; exit 1; }
grep -E "learning: |frames with the SLAM pose" "$work/launch.log" | sed 's/\x1b\[[0-9;]*m//g' | cut -c1-240 || true

python3 - "$work/$json" "$work/launch.log" <<'PY'
import json, re, sys
r = json.load(open(sys.argv[1]))
log = open(sys.argv[2], errors="replace").read()
failures = []
keys = ["frames_learned", "frames_lost", "frames_lost_evaluated", "pct_5cm_5deg_lost", "pct_2cm_2deg_lost",
        "median_translation_cm_lost", "wrong_accepted_lost", "pct_5cm_5deg", "frames_dropped"]
missing = [k for k in keys if k not in r]
if missing:
    failures.append("keys missing from the JSON: %s" % missing)
else:
    print("learn_bag: %d frames learned from, %d lost: %d relocalized, %.1f %% of those within 5 cm / 5 deg "
          "(%.1f %% of all lost frames), 2 cm / 2 deg %.1f %%, median %.2f cm, %d wrong poses accepted"
          % (r["frames_learned"], r["frames_lost"], r["frames_lost_evaluated"], r["pct_5cm_5deg_lost"],
             r["pct_5cm_5deg_lost"] * r["frames_lost_evaluated"] / max(1, r["frames_lost"]),
             r["pct_2cm_2deg_lost"], r["median_translation_cm_lost"], r["wrong_accepted_lost"]))
    if not 250 <= r["frames_lost"] <= 262 or r["frames_learned"] < 238:
        failures.append("frames lost / learned: %d / %d (the bag has 250 / 250, give or take the edges of the "
                        "stretches)" % (r["frames_lost"], r["frames_learned"]))
    # Floors well below the figures of docs/learning.md (at 1.0x alone: 79-91 % relocalized, 48.5-63.4 % of those
    # within 5 cm / 5 deg, 5-21 wrong): this runs beside other tests (ctest -j2), which costs it half the CPU.
    if r["frames_lost_evaluated"] < 0.6 * r["frames_lost"]:
        failures.append("only %d of %d lost frames relocalized" % (r["frames_lost_evaluated"], r["frames_lost"]))
    if r["pct_5cm_5deg_lost"] < 35.0:
        failures.append("lost frames within 5 cm / 5 deg: %.1f %% < 35 %%" % r["pct_5cm_5deg_lost"])
    if r["wrong_accepted_lost"] > 40:
        failures.append("%d wrong poses accepted (> 40)" % r["wrong_accepted_lost"])
# Wall-clock stamps of the node's log lines: [ INFO] [WALL, SIM]: learning: ...
def wall(pattern):
    m = re.search(r"\[ INFO\] \[(\d+\.\d+)[^\]]*\]: learning: " + pattern, log)
    return float(m.group(1)) if m else None
first_kf, first_forest = wall("first keyframe"), wall(r"trained on .*adopted")
if first_kf is None or first_forest is None:
    failures.append("no 'learning: first keyframe' or no adopted forest in the node's log")
else:
    print("learn_bag: the first forest was adopted %.2f s after the first keyframe" % (first_forest - first_kf))
    if first_forest - first_kf > 5.0:
        failures.append("the first forest came %.2f s after the first keyframe (> 5 s)" % (first_forest - first_kf))
for f in failures:
    print("learn_bag: FAIL: " + f)
sys.exit(1 if failures else 0)
PY
