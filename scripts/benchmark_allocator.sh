#!/usr/bin/env bash
# The allocator setting of the tools and the node (btrf/util/allocator.h: fixed mmap and trim thresholds)
# against glibc's defaults (BTRF_DEFAULT_MALLOC=1), in the same run: the RGB-only pipeline through btrf_evaluate (median stage times
# of FRAMES test frames, REPS alternating runs each) and the RGB-D pipeline through btrf_benchmark. Trains the
# models it is not given. Run it on a quiet machine; outputs in out/allocator/.
#   bash scripts/benchmark_allocator.sh [RGB_MODEL [RGBD_MODEL]]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/devel/lib/btrf_relocalization
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=out/allocator
FRAMES=${FRAMES:-50}
REPS=${REPS:-3}
[ -d "$DATA" ] || { echo "benchmark_allocator: $DATA not found" >&2; exit 1; }
[ -x "$BIN/btrf_evaluate" ] || bash scripts/build.sh
mkdir -p "$OUT"
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}  # as launch/relocalizer.launch runs the node
colour=(--fx 525 --fy 525 --cx 320 --cy 240)
rgb=${1:-$OUT/rgb.btrf}
rgbd=${2:-$OUT/rgbd.btrf}
[ -f "$rgb" ] || "$BIN/btrf_train" --mode rgb --dataset "$DATA" --split "$DATA/train.txt" "${colour[@]}" --out "$rgb" --quiet
[ -f "$rgbd" ] || "$BIN/btrf_train" --dataset "$DATA" --split "$DATA/train.txt" --calibration-folds 0 --out "$rgbd" --quiet
awk -v n="$FRAMES" 'NF { f[c++] = $1 } END { for (i = 0; i < n && i < c; ++i) print f[int(i * c / n)] }' \
  "$DATA/test.txt" > "$OUT/frames.txt"
for rep in $(seq "$REPS"); do
  for mode in tuned glibc; do
    env_prefix=()
    [ "$mode" = glibc ] && env_prefix=(env BTRF_DEFAULT_MALLOC=1)
    "${env_prefix[@]}" "$BIN/btrf_evaluate" --model "$rgb" --dataset "$DATA" --split "$OUT/frames.txt" "${colour[@]}" \
      --quiet --json "$OUT/rgb_${mode}_$rep.json" > /dev/null
  done
done
/usr/bin/python3 - "$OUT" "$REPS" <<'PY'
import json, statistics, sys
out, reps = sys.argv[1], int(sys.argv[2])
keys = ["ms_per_frame_median", "ms_descriptor_median", "ms_forest_median", "ms_ransac_median", "ms_refine_median"]
med = {}
for mode in ("tuned", "glibc"):
    runs = [json.load(open(f"{out}/rgb_{mode}_{r}.json")) for r in range(1, reps + 1)]
    med[mode] = {k: statistics.median(r[k] for r in runs) for k in keys}
    med[mode]["pct"] = runs[0]["pct_5cm_5deg"]
print("RGB-only (btrf_evaluate, median over runs of the per-frame medians, ms):")
print("%-22s %10s %10s %8s" % ("stage", "tuned", "glibc", "ratio"))
for k in keys:
    print("%-22s %10.1f %10.1f %8.2f" % (k.replace("_median", ""), med["tuned"][k], med["glibc"][k],
                                         med["glibc"][k] / max(med["tuned"][k], 1e-9)))
print("within 5 cm / 5 deg: %.1f %% (tuned) %.1f %% (glibc)" % (med["tuned"]["pct"], med["glibc"]["pct"]))
PY
common=(--model "$rgbd" --dataset "$DATA" --split "$DATA/test.txt" --frames 20 --repetitions 3 --threads 0)
echo "RGB-D (btrf_benchmark, tuned):"
"$BIN/btrf_benchmark" "${common[@]}" | tee "$OUT/rgbd_tuned.txt" | grep -E "end to end|descriptors|forest|ransac" || true
echo "RGB-D (btrf_benchmark, glibc defaults):"
env BTRF_DEFAULT_MALLOC=1 "$BIN/btrf_benchmark" "${common[@]}" | tee "$OUT/rgbd_glibc.txt" |
  grep -E "end to end|descriptors|forest|ransac" || true
echo "benchmark_allocator: results in $OUT"
