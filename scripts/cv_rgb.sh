#!/usr/bin/env bash
# Cross-validation of an RGB-only configuration on redkitchen's training frames only (docs/rgb_only.md, "Label
# refinement, point map and time"): train.txt is cut into its five 50-frame blocks; fold A leaves out frames 5-44
# of blocks 0, 2 and 4, fold B those of blocks 1 and 3. Each fold trains a forest with the given btrf_train
# flags on the rest and relocalizes its 120 or 80 held-out frames (1-20 frames from a training frame, as the
# interleaved split's test frames are 1-25 from theirs) with the given btrf_evaluate flags. Prints one line:
# the share within 5 cm / 5 deg and 2 cm / 2 deg, the median error, wrong poses (> 25 cm or 10 deg) and frames
# without a pose over the 200 frames. Intrinsics fx = fy = 525 (FX overrides). About a minute per
# configuration on 2 cores; outputs in out/cv_rgb/NAME.*.
#   bash scripts/cv_rgb.sh NAME [btrf_train flags ...] [-- btrf_evaluate flags ...]
#   e.g. bash scripts/cv_rgb.sh default; bash scripts/cv_rgb.sh no_refinement --triangulate 0
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { sed -n '2,12p' "$0"; exit 2; }
name=$1
shift
train_flags=()
eval_flags=()
after=0
for a in "$@"; do
  if [ "$a" = "--" ]; then after=1; continue; fi
  if [ $after = 0 ]; then train_flags+=("$a"); else eval_flags+=("$a"); fi
done
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=out/cv_rgb
[ -d "$DATA" ] || { echo "cv_rgb: $DATA not found" >&2; exit 1; }
[ -x "$BIN/btrf_train" ] || bash scripts/build.sh
mkdir -p "$OUT"
fx=${FX:-525}
intrinsics=(--fx "$fx" --fy "$fx" --cx 320 --cy 240)
awk 'NF { f[n++] = $1 } END {
       for (i = 0; i < n; ++i) {
         b = int(i / 50); j = i % 50; held = (j >= 5 && j < 45)
         print f[i] > (held && b % 2 == 0 ? "'"$OUT"'/A_val.txt" : "'"$OUT"'/A_train.txt")
         print f[i] > (held && b % 2 == 1 ? "'"$OUT"'/B_val.txt" : "'"$OUT"'/B_train.txt")
       } }' "$DATA/train.txt"
for fold in A B; do
  "$BIN/btrf_train" --mode rgb --dataset "$DATA" --split "$OUT/${fold}_train.txt" "${intrinsics[@]}" \
    --calibration-folds 0 --quiet --force --out "$OUT/$name.$fold.btrf" "${train_flags[@]}"
  "$BIN/btrf_evaluate" --model "$OUT/$name.$fold.btrf" --dataset "$DATA" --split "$OUT/${fold}_val.txt" \
    "${intrinsics[@]}" --quiet --csv "$OUT/$name.$fold.csv" "${eval_flags[@]}" > "$OUT/$name.$fold.log"
done
/usr/bin/python3 - "$OUT" "$name" <<'PY'
import csv, statistics, sys
out, name = sys.argv[1], sys.argv[2]
rows = [r for fold in "AB" for r in csv.DictReader(open(f"{out}/{name}.{fold}.csv"))]
posed = [(float(r["translation_cm"]), float(r["rotation_deg"])) for r in rows if r["success"] == "1"]
n = len(rows)
within = lambda cm, deg: 100.0 * sum(t <= cm and a <= deg for t, a in posed) / n
wrong = sum(t > 25 or a > 10 for t, a in posed)
med_t = statistics.median(t for t, _ in posed) if posed else float("nan")
med_a = statistics.median(a for _, a in posed) if posed else float("nan")
print(f"cv_rgb {name}: {n} frames, 5 cm / 5 deg {within(5, 5):.1f} %, 2 cm / 2 deg {within(2, 2):.1f} %, "
      f"median {med_t:.2f} cm {med_a:.2f} deg, wrong {wrong}, without pose {n - len(posed)}")
PY
