#!/usr/bin/env bash
# Cross-validation of a configuration on the training frames of a scene (docs/results.md, "Choosing num_pixels";
# "A verifier that picks or refuses": both scenes): no test list is read unless FOLDS names one. SCENE redkitchen
# (default; 7-Scenes, blocks of 50 frames) or tum (TUM fr1/rpy, blocks of 58, intrinsics from its README or
# TUM_INTRINSICS, e.g. "--fx 525 --fy 525 --cx 319.5 --cy 239.5"). Folds:
#   A, B  the interleaved folds: train.txt is cut into five blocks; A leaves out all but the first and last 5 frames
#         of blocks 0, 2 and 4, B those of blocks 1 and 3 (held-out frames 1-20 frames from a training frame, as
#         test.txt's are from theirs)
#   F     the far-view fold: train_far.txt's first two thirds train, its last third is held out (views farther
#         from the training trajectory, as test_far.txt's)
#   G     the other far-view fold: train_far.txt's first third held out, the rest trains (FOLDS="A B F G")
#   test, test_far  reported, never used to choose: a model trained on train.txt (train_far.txt) with btrf_train's
#         defaults (its calibration folds too), evaluated on test.txt (test_far.txt)
# Each fold trains a forest with the given btrf_train flags on the rest (once: a model with the same scene, mode and
# flags is reused) and relocalizes its held-out frames with the given btrf_evaluate flags. Prints one line per
# fold set: the share within 5 cm / 5 deg and 2 cm / 2 deg, the median error, wrong poses accepted (> 25 cm or
# 10 deg), frames without a pose, the share inside the 95 % ellipsoid and the median time per frame. MODE rgbd:
# btrf_train's defaults (the depth registered to colour as each fold's training frames say, docs/tools.md); MODE
# rgb: redkitchen's colour intrinsics fx = fy = 525 (FX overrides). FOLDS="A B F" by default. Outputs in
# out/cv/SCENE/ (redkitchen: out/cv/).
#   bash scripts/cross_validate.sh MODE NAME [btrf_train flags ...] [-- btrf_evaluate flags ...]
#   e.g. bash scripts/cross_validate.sh rgbd default
#        SCENE=tum bash scripts/cross_validate.sh rgbd px2000 -- --num-pixels 2000
#        bash scripts/cross_validate.sh rgb no_refinement --triangulate 0
# @FOLD@ in an evaluation flag becomes the fold's name (A, B, F): a fold's own second model, e.g. the RGB model of
# scripts/cv_rgb.sh as the SIFT forest of the RGB-D one:
#        bash scripts/cross_validate.sh rgbd with_sift -- --sift-model out/cv_rgb/model_KEY_@FOLD@.btrf
# scripts/cv_table.sh runs a list of configurations over both scenes and prints them side by side.
# About 1-2 minutes per fold on 2 cores with a new model, seconds with a reused one.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { sed -n '2,30p' "$0"; exit 2; }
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
SCENE=${SCENE:-redkitchen}
intrinsics=()
case $SCENE in
  redkitchen)
    DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
    OUT=${CV_OUT:-out/cv}
    if [ "$mode" = rgb ]; then
      fx=${FX:-525}
      intrinsics=(--fx "$fx" --fy "$fx" --cx 320 --cy 240)
    fi ;;
  tum)
    DATA=${BTRF_DATA_DIR:-../shared/data}/tum-fr1-rpy
    OUT=${CV_OUT:-out/cv/tum}
    read -r -a intrinsics <<<"${TUM_INTRINSICS:---fx 517.3 --fy 516.5 --cx 318.6 --cy 255.3}" ;;
  *) echo "cross_validate: SCENE is redkitchen or tum, not '$SCENE'" >&2; exit 2 ;;
esac
FOLDS=${FOLDS:-A B F}
[ -d "$DATA" ] || { echo "cross_validate: $DATA not found (BTRF_DATA_DIR)" >&2; exit 1; }
[ -x "$BIN/btrf_train" ] || bash scripts/build.sh
mkdir -p "$OUT"
# Five blocks of train.txt (50 frames each on redkitchen); the first and last 5 frames of a held-out block train.
awk 'NF { f[n++] = $1 } END {
       size = int(n / 5)
       for (i = 0; i < n; ++i) {
         b = int(i / size); if (b > 4) b = 4; j = i - b * size; held = (j >= 5 && j < size - 5)
         print f[i] > (held && b % 2 == 0 ? "'"$OUT"'/A_val.txt" : "'"$OUT"'/A_train.txt")
         print f[i] > (held && b % 2 == 1 ? "'"$OUT"'/B_val.txt" : "'"$OUT"'/B_train.txt")
       } }' "$DATA/train.txt"
awk 'NF { f[n++] = $1 } END { for (i = 0; i < n; ++i) print f[i] > (3 * i < 2 * n ? "'"$OUT"'/F_train.txt" : "'"$OUT"'/F_val.txt") }' \
  "$DATA/train_far.txt"
awk 'NF { f[n++] = $1 } END { for (i = 0; i < n; ++i) print f[i] > (3 * i >= n ? "'"$OUT"'/G_train.txt" : "'"$OUT"'/G_val.txt") }' \
  "$DATA/train_far.txt"
cp "$DATA/train.txt" "$OUT/test_train.txt"
cp "$DATA/test.txt" "$OUT/test_val.txt"
cp "$DATA/train_far.txt" "$OUT/test_far_train.txt"
cp "$DATA/test_far.txt" "$OUT/test_far_val.txt"
# One model per mode, training flags and fold: the flags' hash names it ("map-beside-the-model": btrf_train's
# defaults since 2026-12-23, the registration, the keypoint map and the map the poses are refined against, so that a
# model cached before is not reused).
key=$(printf '%s\n' map-beside-the-model "calibration ${CAL_FOLDS:-default}" "$mode" "${intrinsics[@]}" "${train_flags[@]}" | md5sum | cut -c1-10)
for fold in $FOLDS; do
  model=$OUT/model_${key}_$fold.btrf
  if [ ! -f "$model" ]; then
    extra=()
    [ "$mode" = rgb ] && extra=(--mode rgb)
    # Each model as a user trains it: its own calibration folds (within the fold's training frames), so that the
    # acceptance bars and the covariance are the ones a model of that many frames has. CAL_FOLDS=0: none (faster).
    [ -n "${CAL_FOLDS:-}" ] && extra+=(--calibration-folds "$CAL_FOLDS")
    "$BIN/btrf_train" "${extra[@]}" --dataset "$DATA" --split "$OUT/${fold}_train.txt" "${intrinsics[@]}" \
      --quiet --force --out "$model.tmp" "${train_flags[@]}" >"$OUT/train_${key}_$fold.log" 2>&1 ||
      { cat "$OUT/train_${key}_$fold.log"; exit 1; }
    # The map (RGB-D: the poses are refined against it) goes with the model: model.btrf.tmp -> model.btrf.tmp.map.pcd.
    if [ -f "$model.tmp.map.pcd" ]; then mv "$model.tmp.map.pcd" "$(dirname "$model")/$(basename "$model" .btrf).map.pcd"; fi
    # So does the SIFT forest of --sift-forest 1 (model.btrf.tmp.sift.btrf).
    if [ -f "$model.tmp.sift.btrf" ]; then mv "$model.tmp.sift.btrf" "$(dirname "$model")/$(basename "$model" .btrf).sift.btrf"; fi
    mv "$model.tmp" "$model"
  fi
  fold_flags=("${eval_flags[@]//@FOLD@/$fold}")
  "$BIN/btrf_evaluate" --model "$model" --dataset "$DATA" --split "$OUT/${fold}_val.txt" "${intrinsics[@]}" \
    --quiet --csv "$OUT/$name.$fold.csv" --candidates "$OUT/$name.$fold.candidates.csv" "${fold_flags[@]}" \
    >"$OUT/$name.$fold.log"
done
/usr/bin/python3 - "$OUT" "$name" "$mode" "$SCENE" $FOLDS <<'PY'
import csv, statistics, sys
out, name, mode, scene, folds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:]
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
    nees = [float(r["nees"]) for r in rows if r["success"] == "1"]
    inside = 100.0 * sum(x <= 12.592 for x in nees) / len(nees) if nees else float("nan")
    print(f"cv {scene} {mode} {name} {label}: {n} frames, 5 cm / 5 deg {within(5, 5):.1f} %, "
          f"2 cm / 2 deg {within(2, 2):.1f} %, median {med([t for t, _ in posed]):.2f} cm "
          f"{med([a for _, a in posed]):.2f} deg, wrong {wrong}, without pose {n - len(posed)}, "
          f"inside 95 % {inside:.1f} %, {ms:.1f} ms per frame")
summary("interleaved (A+B)", [f for f in folds if f in ("A", "B")])
summary("far (F)", [f for f in folds if f == "F"])
summary("far (G)", [f for f in folds if f == "G"])
summary("test.txt", [f for f in folds if f == "test"])
summary("test_far.txt", [f for f in folds if f == "test_far"])
PY
