#!/usr/bin/env bash
# Reproduces the README's Results on ../shared/data/7scenes-redkitchen (train.txt / test.txt) with the
# paper's defaults (T = 5, 5000 pixels per frame, depth 25, N_max = 16 fixed: --max-margin 1000): UBRF, BRF and BTBRF, accuracy
# against N_max, the variants of this package (leaf mean vs mode, DC in the descriptor distance), training
# time, model size and peak memory. About 25 minutes on 2 cores. Outputs in out/redkitchen/. The depth is read at the
# colour pixel as in the paper (--register-depth none; the package registers it by default: docs/results.md).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=out/redkitchen
[ -d "$DATA" ] || { echo "measure_redkitchen: $DATA not found" >&2; exit 1; }
[ -x "$BIN/btrf_train" ] || bash scripts/build.sh
mkdir -p "$OUT"
train() {  # name, extra flags
  local name=$1; shift
  /usr/bin/time -f "peak memory %M KB, wall %e s" "$BIN/btrf_train" --dataset "$DATA" --split "$DATA/train.txt" \
    --out "$OUT/$name.btrf" --force --seed 1 --pixels 5000 --register-depth none "$@" 2>&1 | grep -v "^  tree" | tee "$OUT/train_$name.txt"
}
evaluate() {  # name, model, extra flags
  local name=$1 model=$2; shift 2
  /usr/bin/time -f "peak memory %M KB, wall %e s" "$BIN/btrf_evaluate" --model "$OUT/$model.btrf" --dataset "$DATA" \
    --split "$DATA/test.txt" --quiet --max-margin 1000 --json "$OUT/$name.json" --csv "$OUT/$name.csv" "$@" 2>&1 | tee "$OUT/eval_$name.txt"
}
train brf --lmax 8
train ubrf --lmax 0
train brf_mean --lmax 8 --leaf-mode 0
evaluate btbrf brf --max-leaves 16 --sweep 1,2,4,8,16,32 --plots "$OUT/plots"
evaluate ubrf ubrf --max-leaves 1
evaluate btbrf_dc brf --max-leaves 16 --dc-weight 1
evaluate brf_mean brf_mean --max-leaves 1
evaluate btbrf_mean brf_mean --max-leaves 16
echo "measure_redkitchen: results in $OUT"
