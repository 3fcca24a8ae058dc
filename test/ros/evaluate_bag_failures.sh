#!/usr/bin/env bash
# evaluate_bag_failures: btrf_evaluate_bag --live never hangs and never reports success on nothing.
#  1. no relocalizer at all: it waits for ~ready at most --ready-timeout, then exits 1 saying so;
#  2. the bag plays (rosbag play --clock) but nothing publishes a result: it ends within --idle-timeout of the bag's
#     end, writes its JSON (0 frames) and exits 1 naming the cause ("only 0 of 30 frames got a result");
#  3. the relocalizer is ready but the bag never plays: it exits 1 after --start-timeout ("did not start").
# usage: evaluate_bag_failures.sh TOOL_DIR BAG WORK_DIR   (BAG: the fixture scene's 30 test frames at 5 Hz)
set -euo pipefail
tools=$1
bag=$2
work=$3
rm -rf "$work"
mkdir -p "$work"
[ -f "$bag" ] || { echo "evaluate_bag_failures: FAIL: no fixture bag $bag (built by the tests target)"; exit 1; }
# shellcheck source=test/ros/sim_master.sh
source "$(dirname "$0")/sim_master.sh"
start_sim_master "$tools" "$work" 12400
fail() { echo "evaluate_bag_failures: FAIL: $*"; exit 1; }

# 1. Nobody says ready.
expect_failure "evaluate_bag_failures: 1 (no relocalizer)" "$work/1.log" \
  "did not say it is ready on /relocalizer/ready within 3 s" 20 \
  "$tools/btrf_evaluate_bag" --live --ground-truth "$bag" --ready-timeout 3 --json "$work/1.json"

# 2. The bag plays (30 frames at 5 Hz: 6 s), nothing publishes a result.
t0=$(date +%s.%N)
"$tools/btrf_evaluate_bag" --live --ground-truth "$bag" --ready-topic '' --idle-timeout 2 --json "$work/2.json" \
  >"$work/2.log" 2>&1 &
eval_pid=$!
pids+=($eval_pid)
sleep 1
rosbag play --clock --hz=1000 -q -d 0.5 "$bag" >"$work/play.log" 2>&1
t_end=$(date +%s.%N)
rc=0
wait "$eval_pid" || rc=$?
t_exit=$(date +%s.%N)
[ "$rc" -ne 0 ] || { cat "$work/2.log"; fail "2: exit 0 with no result"; }
after=$(python3 -c "print(round($t_exit - $t_end, 1))")
python3 -c "import sys; sys.exit(0 if $after < 10 else 1)" || fail "2: exited $after s after the bag ended (idle 2 s)"
grep -q "only 0 of 30 frames got a result" "$work/2.log" || { cat "$work/2.log"; fail "2: no message"; }
[ -f "$work/2.json" ] || fail "2: no JSON written"
echo "evaluate_bag_failures: 2 (no result): exit $rc, $after s after the bag ended: $(grep -o 'error: .*' "$work/2.log" | cut -c1-160)"

# 3. Ready, but no bag.
rostopic pub -l /relocalizer/ready std_msgs/Bool true >"$work/pub.log" 2>&1 &
pids+=($!)
expect_failure "evaluate_bag_failures: 3 (no bag)" "$work/3.log" "the bag did not start within 3 s" 30 \
  "$tools/btrf_evaluate_bag" --live --ground-truth "$bag" --start-timeout 3 --json "$work/3.json"
echo "evaluate_bag_failures: passed"
