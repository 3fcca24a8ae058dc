#!/usr/bin/env bash
# The README's Performance figures on ../shared/data/7scenes-redkitchen: trains the default forest (timed, peak
# memory, model size), then btrf_benchmark (stage medians and IQR over frames x repetitions, 1 thread and all
# threads, accuracy of the same runs) of the defaults (adaptive backtracking) against the paper's fixed N_max = 16
# and a fixed N_max = 4, as ratios in the same run. About 10 minutes on 2 cores; run it on a quiet machine.
# Outputs in out/perf/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=out/perf
FRAMES=${FRAMES:-20}
REPS=${REPS:-5}
[ -d "$DATA" ] || { echo "benchmark_redkitchen: $DATA not found" >&2; exit 1; }
[ -x "$BIN/btrf_benchmark" ] || bash scripts/build.sh
mkdir -p "$OUT"
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}  # as launch/relocalizer.launch runs the node
/usr/bin/time -f "training: peak memory %M KB, wall %e s, CPU %U s user" "$BIN/btrf_train" --dataset "$DATA" \
  --split "$DATA/train.txt" --out "$OUT/default.btrf" --force --quiet 2>&1 | tee "$OUT/train.txt"
common=(--model "$OUT/default.btrf" --dataset "$DATA" --split "$DATA/test.txt" --frames "$FRAMES" --repetitions "$REPS")
# The defaults (N_max 16, adaptive max_margin 4) against the paper's fixed N_max = 16 and a fixed N_max = 4.
"$BIN/btrf_benchmark" "${common[@]}" --compare-max-margin 1000 | tee "$OUT/benchmark_fixed16.txt"
"$BIN/btrf_benchmark" "${common[@]}" --compare-max-leaves 4 --compare-max-margin 1000 --threads 1 |
  tee "$OUT/benchmark_fixed4.txt"
echo "benchmark_redkitchen: results in $OUT"
