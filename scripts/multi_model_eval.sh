#!/usr/bin/env bash
# Three models in one btrf_evaluate run (docs/results.md, "Several models in one relocalizer"): redkitchen's
# train.txt, the TUM scene's train.txt and the demo's synthetic room, each scene's test.txt and far-view list
# relocalized by the set (--true-model: that scene's model) and by its own model alone, one after the other on the
# same machine. Prints one markdown table: within 5 cm / 5 deg alone and in the set, frames in the wrong model,
# poses per model, and the median time per frame of each.
#   bash scripts/multi_model_eval.sh
# The models are trained once into out/multi/ (btrf_train's defaults; about 5 minutes on 2 cores), then reused.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}
OUT=out/multi
THREADS=${THREADS:-2}
[ -x "$BIN/btrf_evaluate" ] || bash scripts/build.sh --no-tests
for d in 7scenes-redkitchen tum-fr1-rpy; do
  [ -d "$DATA/$d" ] || { echo "multi_model_eval: $DATA/$d not found (BTRF_DATA_DIR)" >&2; exit 1; }
done
mkdir -p "$OUT"
TUM=(--fx 517.3 --fy 516.5 --cx 318.6 --cy 255.3)
[ -f "$OUT/redkitchen.btrf" ] || "$BIN/btrf_train" --dataset "$DATA/7scenes-redkitchen" \
  --split "$DATA/7scenes-redkitchen/train.txt" --out "$OUT/redkitchen.btrf" --quiet --force
[ -f "$OUT/tum.btrf" ] || "$BIN/btrf_train" --dataset "$DATA/tum-fr1-rpy" --split "$DATA/tum-fr1-rpy/train.txt" \
  "${TUM[@]}" --out "$OUT/tum.btrf" --quiet --force
[ -d "$OUT/scene" ] || "$BIN/btrf_make_synthetic" --out "$OUT/scene" --seed 1 >/dev/null  # the demo's room
[ -f "$OUT/synthetic.btrf" ] ||
  "$BIN/btrf_train" --dataset "$OUT/scene" --split "$OUT/scene/train.txt" --out "$OUT/synthetic.btrf" --quiet --force
models=(--model "$OUT/redkitchen.btrf" --model "$OUT/tum.btrf" --model "$OUT/synthetic.btrf")
rows=$OUT/rows.txt
: >"$rows"
for case in "redkitchen 0 7scenes-redkitchen test" "redkitchen 0 7scenes-redkitchen test_far" \
            "tum 1 tum-fr1-rpy test" "tum 1 tum-fr1-rpy test_far" "synthetic 2 scene test"; do
  read -r scene index dir list <<<"$case"
  root=$DATA/$dir
  [ "$scene" = synthetic ] && root=$OUT/scene
  flags=(--dataset "$root" --split "$root/$list.txt" --threads "$THREADS" --quiet)
  [ "$scene" = tum ] && flags+=("${TUM[@]}")
  "$BIN/btrf_evaluate" --model "$OUT/$scene.btrf" "${flags[@]}" --json "$OUT/$scene.$list.alone.json" >/dev/null
  "$BIN/btrf_evaluate" "${models[@]}" --true-model "$index" "${flags[@]}" --json "$OUT/$scene.$list.set.json" >/dev/null
  echo "$scene $list $OUT/$scene.$list.alone.json $OUT/$scene.$list.set.json" >>"$rows"
done
/usr/bin/python3 - "$rows" <<'PY' | tee "$OUT/table.md"
import json, sys
print("| scene | list | 5 cm / 5 deg alone | in the set of 3 | wrong model | poses per model | ms alone | ms in the set | ratio |")
print("|---|---|---|---|---|---|---|---|---|")
for line in open(sys.argv[1]):
    scene, lst, a, s = line.split()
    a, s = json.load(open(a)), json.load(open(s))
    ta, ts = a["ms_per_frame_median"], s["ms_per_frame_median"]
    per = ", ".join(f"{k} {v}" for k, v in s["frames_per_model"].items())
    print(f"| {scene} | {lst}.txt | {a['pct_5cm_5deg']:.1f} % | {s['pct_5cm_5deg']:.1f} % | {s['wrong_model']} | {per} | "
          f"{ta:.1f} | {ts:.1f} | {ts / ta:.2f} |")
PY
