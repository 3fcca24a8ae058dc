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
/usr/bin/python3 - "$OUT" "$RUNS" $PIXELS <<'PY'
import re, statistics, sys
out, runs, pixels = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
stages = ["descriptors (WHT)", "forest (descent+backtrack)", "preemptive RANSAC", "refinement", "end to end"]
def parse(path):
    got, threads = {}, None
    for line in open(path):
        m = re.match(r"\s+baseline, (\d) thread", line)
        if m: threads = int(m.group(1))
        for s in stages:
            m = re.match(r"\s+" + re.escape(s) + r"\s+([\d.]+) ms", line)
            if m and threads: got[(threads, s)] = float(m.group(1))
        m = re.search(r"([\d.]+) % within 5 cm / 5 deg, median ([\d.]+) cm", line)
        if m and threads: got[(threads, "accuracy")] = f"{m.group(1)} %, {m.group(2)} cm"
    return got
res = {p: [parse(f"{out}/px{p}_run{r}.txt") for r in range(1, runs + 1)] for p in pixels}
print(f"median over {runs} runs of btrf_benchmark's medians (ms); ratio against num_pixels {pixels[0]}")
for threads in (1, 2):
    print(f"{threads} thread{'s' if threads > 1 else ''}:" + "".join(f"  {p:>14}" for p in pixels))
    for s in stages:
        med = {p: statistics.median(r[(threads, s)] for r in res[p]) for p in pixels}
        print(f"  {s:28}" + "".join(f"  {med[p]:6.2f} ({med[p] / med[pixels[0]]:.2f})" for p in pixels))
    print(f"  {'20 frames: 5/5, median':28}" + "".join(f"  {res[p][0][(threads, 'accuracy')]}" for p in pixels))
PY
