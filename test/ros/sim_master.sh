# Sourced by the shell tests that run ROS nodes against a master of their own (evaluate_bag_failures.sh,
# tf_rate.sh): start_sim_master TOOL_DIR WORK_DIR PORT_BASE sources the devel space, points ROS_HOME into WORK_DIR,
# starts roscore on a port in [PORT_BASE, PORT_BASE + 400) with /use_sim_time true, and kills it and every pid in
# `pids` on exit. expect_failure NAME LOG MESSAGE MAX_S CMD... runs CMD (output to LOG) and fails the test unless it
# exits non-zero within MAX_S seconds with MESSAGE in LOG (`fail` is the caller's).
pids=()
start_sim_master() {
  set +u  # setup.bash reads unset variables
  source "$1/../../setup.bash"
  set -u
  export ROS_HOME="$2/ros_home" ROS_HOSTNAME=localhost
  port=$(($3 + RANDOM % 400))
  export ROS_MASTER_URI="http://localhost:$port"
  trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; pkill -f "rosmaster.*$port" 2>/dev/null || true' EXIT
  roscore -p "$port" >"$2/roscore.log" 2>&1 &
  pids+=($!)
  for _ in $(seq 100); do rosparam set /use_sim_time true 2>/dev/null && break; sleep 0.2; done
}
expect_failure() {
  local name=$1 log=$2 message=$3 max_s=$4
  shift 4
  local t0 t
  t0=$(date +%s.%N)
  if "$@" >"$log" 2>&1; then fail "$name: exit 0"; fi
  t=$(python3 -c "print(round($(date +%s.%N) - $t0, 1))")
  grep -q "$message" "$log" || { cat "$log"; fail "$name: no message '$message'"; }
  python3 -c "import sys; sys.exit(0 if $t < $max_s else 1)" || fail "$name: took $t s (at most $max_s)"
  echo "$name: exit 1 after $t s: $(grep -o 'error: .*' "$log" | cut -c1-160)"
}
