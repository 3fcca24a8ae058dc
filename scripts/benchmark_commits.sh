#!/usr/bin/env bash
# Times the RGB-D pipeline of another commit against this working tree in the same run (docs/results.md,
# Performance): both built alike (Release, without ROS: BTRF_WITH_ROS=OFF), btrf_benchmark of each on the same
# model and the same 20 frames spread over redkitchen's test.txt (3 timed repetitions each, 1 and 2 threads), the
# two alternated RUNS times (default 3) so that a slow minute of the machine hits both; prints the median over
# the runs of each stage's median, the ratio against REF, and the accuracy of both on those frames.
#   bash scripts/benchmark_commits.sh REF [MODEL]   REF: a commit (e.g. HEAD~1, main); MODEL default: a model
#   trained on train.txt (--calibration-folds 0) into out/benchmark_commits/. RUNS=3 FRAMES=20 REPS=3
# REF is checked out and built in ${TMPDIR:-/tmp}/btrf_benchmark_REF (outside the source tree: rospack would find
# its package.xml); this tree in build_benchmark/. About 5 minutes of building the first time on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
ref=${1:?"usage: $0 REF [MODEL]"}
DATA=${BTRF_DATA_DIR:-../shared/data}/7scenes-redkitchen
OUT=out/benchmark_commits
RUNS=${RUNS:-3}
[ -d "$DATA" ] || { echo "benchmark_commits: $DATA not found (BTRF_DATA_DIR)" >&2; exit 1; }
sha=$(git rev-parse --verify "$ref^{commit}") || { echo "benchmark_commits: no commit $ref" >&2; exit 1; }
mkdir -p "$OUT"
export CCACHE_DIR=${CCACHE_DIR:-$PWD/build_ccache}
build() {  # source folder, build folder (its log: build.log there)
  mkdir -p "$2"
  cmake -S "$1" -B "$2" -DBTRF_WITH_ROS=OFF -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER=ccache \
    >"$2/build.log" 2>&1 && cmake --build "$2" -j"$(nproc)" --target btrf_benchmark btrf_train >>"$2/build.log" 2>&1 ||
    { tail -30 "$2/build.log"; echo "benchmark_commits: building $1 failed" >&2; exit 1; }
}
ref_src=${TMPDIR:-/tmp}/btrf_benchmark_${sha:0:12}
if [ ! -d "$ref_src" ]; then
  git worktree add --detach -f "$ref_src" "$sha" >/dev/null 2>&1 ||
    { echo "benchmark_commits: git worktree add $ref_src failed" >&2; exit 1; }
fi
echo "benchmark_commits: building $ref (${sha:0:12}) in $ref_src and this tree in build_benchmark/ ($(date +%T))"
build "$ref_src" "$ref_src/build"
build . build_benchmark
model=${2:-$OUT/train.btrf}
# Trained by the reference's btrf_train: this tree reads older model formats, not the other way round.
[ -f "$model" ] || "$ref_src/build/bin/btrf_train" --dataset "$DATA" --split "$DATA/train.txt" --calibration-folds 0 \
  --quiet --out "$model"
export OMP_WAIT_POLICY=PASSIVE
for run in $(seq "$RUNS"); do
  for which in ref this; do
    bin=build_benchmark/bin
    [ "$which" = ref ] && bin=$ref_src/build/bin
    "$bin/btrf_benchmark" --model "$model" --dataset "$DATA" --split "$DATA/test.txt" --frames "${FRAMES:-20}" \
      --repetitions "${REPS:-3}" --threads 1,0 >"$OUT/${which}_run$run.txt"
  done
done
/usr/bin/python3 scripts/benchmark_table.py "${sha:0:12} ($ref) against this tree" \
  "$ref=$(seq -f "$OUT/ref_run%g.txt" "$RUNS" | paste -sd,)" "this=$(seq -f "$OUT/this_run%g.txt" "$RUNS" | paste -sd,)"
