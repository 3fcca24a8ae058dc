#!/usr/bin/env bash
# Times the RGB-D pipeline at several num_pixels in the same run (docs/results.md, "Choosing num_pixels"):
# btrf_benchmark on 20 frames spread over redkitchen's test.txt, 3 timed repetitions each, 1 and 2 threads, the
# configurations alternated RUNS times (default 3) so that a slow minute of the machine hits each of them; prints
# the median over the runs of each stage's median and the ratio against the first configuration.
#   bash scripts/benchmark_num_pixels.sh [MODEL]   (default: a model trained on train.txt into out/num_pixels/)
#   PIXELS="5000 3000 2000" RUNS=3 FRAMES=20 REPS=3
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=out/num_pixels
PIXELS=${PIXELS:-5000 3000 2000}
RUNS=${RUNS:-3}
[ -d "$DATA" ] || { echo "benchmark_num_pixels: $DATA not found (BTRF_DATA_DIR)" >&2; exit 1; }
[ -x "$BIN/btrf_benchmark" ] || bash scripts/build.sh
mkdir -p "$OUT"
model=${1:-$OUT/train.btrf}
[ -f "$model" ] || "$BIN/btrf_train" --dataset "$DATA" --split "$DATA/train.txt" --calibration-folds 0 --quiet \
  --out "$model"
export OMP_WAIT_POLICY=PASSIVE
for run in $(seq "$RUNS"); do
  for p in $PIXELS; do
    "$BIN/btrf_benchmark" --model "$model" --dataset "$DATA" --split "$DATA/test.txt" --frames "${FRAMES:-20}" \
      --repetitions "${REPS:-3}" --threads 1,0 --num-pixels "$p" >"$OUT/px${p}_run$run.txt"
  done
done
configs=()
for p in $PIXELS; do
  files=$(seq -f "$OUT/px${p}_run%g.txt" "$RUNS" | paste -sd,)
  configs+=("$p=$files")
done
/usr/bin/python3 scripts/benchmark_table.py "num_pixels" "${configs[@]}"
