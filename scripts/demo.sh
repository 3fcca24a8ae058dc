#!/usr/bin/env bash
# Sets everything up and runs the main job on the embedded default scene: generates the synthetic room,
# trains a forest on its training frames, relocalizes its test frames and prints the accuracy table.
# Outputs go to out/demo/ (scene, model, CSV, JSON, plots).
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
"$BIN/btrf_evaluate" --model "$OUT/synthetic.btrf" --dataset "$OUT/scene" --split "$OUT/scene/test.txt" \
  --sweep 1,2,4,8,16 --csv "$OUT/results.csv" --json "$OUT/results.json" --plots "$OUT/plots"
echo "demo: results in $OUT (results.csv, results.json, plots/error_cdf.png, plots/accuracy_vs_nmax.png)"
