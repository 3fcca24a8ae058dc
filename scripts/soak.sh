#!/usr/bin/env bash
# Soak test of the relocalizer (README, Reliability): the fixture scene streamed at 30 Hz with a corrupted
# frame every 3 s, odometry sometimes missing or late, ~relocalize called without pause from a second process,
# truncated models on ~load_model every 15 s, and the nodelet manager killed (SIGKILL) and respawned at 85 %
# of the run (half-way in runs under 2 minutes); memory is compared between the end of the warm-up (20 % of
# the run, at most 30 s) and the restart. Prints the figures (frames, rejections with reasons, latency, memory) and exits 1 when a check
# fails (crash, deadlock, a corrupted frame given a pose, a wrong map -> odom, memory growth over 10 %...).
#
#   bash scripts/soak.sh [DURATION_S]        default 600 (or $DURATION)
# Environment: BUILD (build folder, default build), OUT (default out/soak), NODELET (true: the nodelet in a
# respawned manager; false: relocalizer_node, e.g. in a sanitizer build), RESTART_AT (s, -1: no restart),
# NODE_PREFIX (launch-prefix of relocalizer_node), MAX_RSS_GROWTH_PCT (10).
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION=${1:-${DURATION:-600}}
BUILD=${BUILD:-build}
OUT=$(realpath -m "${OUT:-out/soak}")
NODELET=${NODELET:-true}
if [ -z "${RESTART_AT:-}" ]; then
  if [ "$NODELET" != true ]; then RESTART_AT=-1
  elif [ "$DURATION" -ge 120 ]; then RESTART_AT=$(( DURATION * 85 / 100 ))
  else RESTART_AT=$(( DURATION / 2 )); fi
fi
[ -f "$BUILD/CMakeCache.txt" ] || { echo "soak: no build in $BUILD (run scripts/build.sh)"; exit 1; }
cmake --build "$BUILD" -j"$(nproc)" --target btrf_soak_harness relocalizer_node btrf_ros btrf_ros_test_fixture \
  >"$BUILD/soak_build.log" 2>&1 || { tail -30 "$BUILD/soak_build.log"; exit 1; }
MODEL=$(realpath "$BUILD/test_fixture/synthetic_320x240.btrf")
rm -rf "$OUT"; mkdir -p "$OUT/log"
set +u; source "$BUILD/devel/setup.bash"; set -u
export ROS_HOME="$OUT/ros_home" ROS_LOG_DIR="$OUT/log" OMP_WAIT_POLICY=PASSIVE
PORT=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("",0)); print(s.getsockname()[1])')
export ROS_MASTER_URI=http://localhost:$PORT
export ROS_HOSTNAME=${ROS_HOSTNAME:-localhost}  # no dependence on the machine's hostname resolving
echo "soak: $DURATION s, nodelet=$NODELET, restart at $RESTART_AT s, build $BUILD, output $OUT"
status=0
timeout --signal=INT --kill-after=20 $(( DURATION + 180 )) \
  roslaunch -p "$PORT" --screen test/soak/soak.launch model:="$MODEL" out:="$OUT" duration:="$DURATION" \
  restart_at:="$RESTART_AT" nodelet:="$NODELET" node_prefix:="${NODE_PREFIX:-}" \
  max_rss_growth_pct:="${MAX_RSS_GROWTH_PCT:-10}" >"$OUT/roslaunch.log" 2>&1 || status=$?
if [ $status -ne 0 ]; then echo "soak: roslaunch exited $status (timeout: 124)"; tail -30 "$OUT/roslaunch.log"; fi
/usr/bin/python3 - "$OUT" <<'PY' || status=1
import json, sys, os
out = sys.argv[1]
ok = True
for name in ("soak_stream.json", "soak_service.json"):
    path = os.path.join(out, name)
    if not os.path.exists(path):
        print(f"soak: {name} missing (the harness did not finish)"); ok = False; continue
    s = json.load(open(path))
    ok &= s["ok"]
    for f in s["failures"]:
        print(f"soak: FAILED ({name}): {f}")
st = json.load(open(os.path.join(out, "soak_stream.json"))) if os.path.exists(os.path.join(out, "soak_stream.json")) else None
sv = json.load(open(os.path.join(out, "soak_service.json"))) if os.path.exists(os.path.join(out, "soak_service.json")) else None
if st:
    print(f"soak: frames sent {st['frames_sent']}, processed {st['frames_processed']}, without result {st['frames_without_result']}"
          f" (node's frames_dropped {st['frames_dropped_node']}); corrupted sent {st['corrupted_sent']}, rejected with a reason {st['corrupted_rejected']}")
    for k, v in st["per_kind"].items():
        print(f"soak:   {k:18s} sent {v['sent']:6d} processed {v['processed']:6d} with pose {v['with_pose']:6d}"
              f" over 25 cm / 10 deg {v.get('over_25cm_10deg', 0):4d}")
    for r, n in st["rejection_reasons"].items():
        print(f"soak:   rejected {n:5d}  {r}")
    if "outlier_inlier_pct_median" in st:
        print(f"soak: inlier ratio of the poses over 25 cm / 10 deg off: median {st['outlier_inlier_pct_median']:.2f} %,"
              f" max {st['outlier_inlier_pct_max']:.2f} %; of the good frames within 5 cm / 5 deg: 1st percentile"
              f" {st['good_inlier_pct_p1']:.2f} %, min {st['good_inlier_pct_min']:.2f} %")
    print(f"soak: latency median {st['latency_ms_median']:.1f} ms, p99 {st['latency_ms_p99']:.1f} ms, max {st['latency_ms_max']:.1f} ms;"
          f" good frames within 5 cm / 5 deg {st['good_within_5cm_5deg']}")
    print(f"soak: RSS start {st['rss_kb_start']} kB, end {st['rss_kb_end']} kB ({st['rss_growth_pct']:+.2f} %), peak {st['rss_kb_peak']} kB;"
          f" per minute {st['rss_kb_per_minute']}")
    print(f"soak: longest gap between results {st['max_result_gap_s']:.2f} s; map->odom published {st['tf_map_odom']} times,"
          f" {st['tf_map_odom_bad']} wrong, {st['tf_map_odom_across_odom_gap']} from odometry interpolated across a gap (worst"
          f" {st['tf_map_odom_across_odom_gap_worst_m']:.3f} m / {st['tf_map_odom_across_odom_gap_worst_deg']:.1f} deg),"
          f" {st['poses_off_by_over_25cm_10deg']} poses over 25 cm / 10 deg off; odom withheld for {st['odom_withheld']} frames, late for {st['odom_late']};"
          f" restart at {st['restart_at_s']:.0f} s, results again after {st['recovered_after_s']:.1f} s")
if sv:
    print(f"soak: ~relocalize calls {sv['relocalize_calls']} ({sv['relocalize_with_pose']} with a pose, {sv['relocalize_unavailable']} unavailable,"
          f" {sv['relocalize_hung']} hung), call median {sv['call_ms_median']:.0f} ms, p99 {sv['call_ms_p99']:.0f} ms;"
          f" truncated models rejected {sv['truncated_model_rejected']}/{sv['load_model_injections']}, pose right after {sv['pose_right_after_rejected_model']},"
          f" racing writer: {sv['race_loaded']} loaded / {sv['race_rejected']} rejected, restored {sv['good_model_restored']}")
sys.exit(0 if ok else 1)
PY
# Sanitizer reports of the relocalizer (sanitizer builds) end up in its log.
if grep -rlE "ERROR: AddressSanitizer|runtime error:|WARNING: ThreadSanitizer|ERROR: LeakSanitizer" "$OUT/log" \
    "$OUT/roslaunch.log" 2>/dev/null; then
  echo "soak: sanitizer reports in the logs above"; status=1
fi
[ $status -eq 0 ] && echo "soak: PASSED" || echo "soak: FAILED"
exit $status
