#!/usr/bin/env bash
# Cross-validation of a configuration on redkitchen's training frames only (docs/results.md, "Choosing num_pixels"):
# no test list is read. Three folds:
#   A, B  the interleaved folds: train.txt is cut into its five 50-frame blocks; A leaves out frames 5-44 of
#         blocks 0, 2 and 4, B those of blocks 1 and 3 (120 + 80 held-out frames, 1-20 frames from a training
#         frame, as test.txt's frames are 1-25 from theirs)
#   F     the far-view fold: train_far.txt's first 200 frames train, its last 100 are held out (views farther
#         from the training trajectory, as test_far.txt's)
# Each fold trains a forest with the given btrf_train flags on the rest (once: a model with the same mode and
# flags is reused) and relocalizes its held-out frames with the given btrf_evaluate flags. Prints one line per
# fold set: the share within 5 cm / 5 deg and 2 cm / 2 deg, the median error, wrong poses accepted (> 25 cm or
# 10 deg), frames without a pose, and the median time per frame. MODE rgbd: btrf_train's defaults (the depth
# registered to colour as each fold's training frames say, docs/tools.md); MODE rgb colour intrinsics fx = fy = 525
# (FX overrides). FOLDS="A B F" by default. Outputs in out/cv/.
#   bash scripts/cross_validate.sh MODE NAME [btrf_train flags ...] [-- btrf_evaluate flags ...]
#   e.g. bash scripts/cross_validate.sh rgbd default
#        bash scripts/cross_validate.sh rgbd px2000 -- --num-pixels 2000
#        bash scripts/cross_validate.sh rgb no_refinement --triangulate 0
# @FOLD@ in an evaluation flag becomes the fold's name (A, B, F): a fold's own second model, e.g. the RGB model of
# scripts/cv_rgb.sh as the SIFT forest of the RGB-D one:
#        bash scripts/cross_validate.sh rgbd with_sift -- --sift-model out/cv_rgb/model_KEY_@FOLD@.btrf
# About 1-2 minutes per fold on 2 cores with a new model, seconds with a reused one.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { sed -n '2,22p' "$0"; exit 2; }
mode=$1 name=$2
shift 2
case $mode in rgbd|rgb) ;; *) echo "cross_validate: MODE is rgbd or rgb, not '$mode'" >&2; exit 2 ;; esac
train_flags=()
eval_flags=()
after=0
for a in "$@"; do
  if [ "$a" = "--" ]; then after=1; continue; fi
  if [ $after = 0 ]; then train_flags+=("$a"); else eval_flags+=("$a"); fi
done
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=${CV_OUT:-out/cv}
FOLDS=${FOLDS:-A B F}
[ -d "$DATA" ] || { echo "cross_validate: $DATA not found (BTRF_DATA_DIR)" >&2; exit 1; }
[ -x "$BIN/btrf_train" ] || bash scripts/build.sh
mkdir -p "$OUT"
intrinsics=()
if [ "$mode" = rgb ]; then
  fx=${FX:-525}
  intrinsics=(--fx "$fx" --fy "$fx" --cx 320 --cy 240)
fi
awk 'NF { f[n++] = $1 } END {
       for (i = 0; i < n; ++i) {
         b = int(i / 50); j = i % 50; held = (j >= 5 && j < 45)
         print f[i] > (held && b % 2 == 0 ? "'"$OUT"'/A_val.txt" : "'"$OUT"'/A_train.txt")
         print f[i] > (held && b % 2 == 1 ? "'"$OUT"'/B_val.txt" : "'"$OUT"'/B_train.txt")
       } }' "$DATA/train.txt"
awk 'NF { print $1 > (n++ < 200 ? "'"$OUT"'/F_train.txt" : "'"$OUT"'/F_val.txt") }' "$DATA/train_far.txt"
# One model per mode, training flags and fold: the flags' hash names it ("map-beside-the-model": btrf_train's
# defaults since 2026-12-23, the registration, the keypoint map and the map the poses are refined against, so that a
# model cached before is not reused).
key=$(printf '%s\n' map-beside-the-model "$mode" "${intrinsics[@]}" "${train_flags[@]}" | md5sum | cut -c1-10)
for fold in $FOLDS; do
  model=$OUT/model_${key}_$fold.btrf
  if [ ! -f "$model" ]; then
    extra=()
    [ "$mode" = rgb ] && extra=(--mode rgb)
    "$BIN/btrf_train" "${extra[@]}" --dataset "$DATA" --split "$OUT/${fold}_train.txt" "${intrinsics[@]}" \
      --calibration-folds 0 --quiet --force --out "$model.tmp" "${train_flags[@]}" >"$OUT/train_${key}_$fold.log" 2>&1 ||
      { cat "$OUT/train_${key}_$fold.log"; exit 1; }
    # The map (RGB-D: the poses are refined against it) goes with the model: model.btrf.tmp -> model.btrf.tmp.map.pcd.
    if [ -f "$model.tmp.map.pcd" ]; then mv "$model.tmp.map.pcd" "$(dirname "$model")/$(basename "$model" .btrf).map.pcd"; fi
    mv "$model.tmp" "$model"
  fi
  fold_flags=("${eval_flags[@]//@FOLD@/$fold}")
  "$BIN/btrf_evaluate" --model "$model" --dataset "$DATA" --split "$OUT/${fold}_val.txt" "${intrinsics[@]}" \
    --quiet --csv "$OUT/$name.$fold.csv" "${fold_flags[@]}" >"$OUT/$name.$fold.log"
done
/usr/bin/python3 - "$OUT" "$name" "$mode" $FOLDS <<'PY'
import csv, statistics, sys
out, name, mode, folds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
def summary(label, fs):
    rows = [r for f in fs for r in csv.DictReader(open(f"{out}/{name}.{f}.csv"))]
    if not rows:
        return
    posed = [(float(r["translation_cm"]), float(r["rotation_deg"])) for r in rows if r["success"] == "1"]
    n = len(rows)
    within = lambda cm, deg: 100.0 * sum(t <= cm and a <= deg for t, a in posed) / n
    wrong = sum(t > 25 or a > 10 for t, a in posed)
    med = lambda xs: statistics.median(xs) if xs else float("nan")
    ms = med([float(r["ms_total"]) for r in rows if r.get("ms_total")])
    print(f"cv {mode} {name} {label}: {n} frames, 5 cm / 5 deg {within(5, 5):.1f} %, 2 cm / 2 deg {within(2, 2):.1f} %, "
          f"median {med([t for t, _ in posed]):.2f} cm {med([a for _, a in posed]):.2f} deg, wrong {wrong}, "
          f"without pose {n - len(posed)}, {ms:.1f} ms per frame")
summary("interleaved (A+B)", [f for f in folds if f in "AB"])
summary("far (F)", [f for f in folds if f == "F"])
PY
