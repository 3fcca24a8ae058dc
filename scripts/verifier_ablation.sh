#!/usr/bin/env bash
# The verifier's ablation on the far-view folds of both scenes (docs/results.md, "The SIFT forest as a candidate"):
# each candidate source and the refinement on and off, the verifier off, and what the verifier refused (by rule,
# and how many of the refused frames' best candidates were in fact within 5 cm / 5 deg or wrong). Runs
# scripts/cross_validate.sh per configuration (the models are its cached ones) and prints one markdown table.
#   bash scripts/verifier_ablation.sh
# FOLDS="F G" by default (add test_far to report the test lists too; they choose nothing). The SIFT forest's rows
# need an RGB model per fold, as scripts/cv_rgb.sh trains them: SIFT_RK and SIFT_TUM name them with @FOLD@ (default
# the cv_rgb.sh cache of out/cv_rgb and out/cv_rgb/tum); a scene without them skips those rows and says so.
# Writes out/cv/ablation.md. Minutes with cached models (the first run trains them: about 3 minutes per model).
set -euo pipefail
cd "$(dirname "$0")/.."
export FOLDS=${FOLDS:-F G}
first_model() { ls "$1"/model_*_F.btrf 2>/dev/null | head -n 1 | sed 's/_F\.btrf$/_@FOLD@.btrf/'; }
SIFT_RK=${SIFT_RK:-$(first_model out/cv_rgb)}
SIFT_TUM=${SIFT_TUM:-$(first_model out/cv_rgb/tum)}
configs=(
  "defaults|"
  "no keypoint stage|--keypoint-stage 0"
  "no refinement|--map-refinement 0"
  "forest only (no keypoints, no refinement)|--keypoint-stage 0 --map-refinement 0"
  "SIFT forest candidate|@SIFT@"
  "SIFT forest on every frame|@SIFT@ --verifier-sift-below-share 1.01"
  "verifier off (keypoint stage, every pose refined)|--verifier 0"
)
lines=out/cv/ablation.lines
mkdir -p out/cv
: >"$lines"
for scene in redkitchen tum; do
  sift=$SIFT_RK
  [ "$scene" = tum ] && sift=$SIFT_TUM
  for c in "${configs[@]}"; do
    label=${c%%|*} flags=${c#*|}
    name=ablation_$(printf '%s' "$label" | md5sum | cut -c1-8)
    if [[ $flags == *@SIFT@* ]]; then
      if [ -z "$sift" ]; then
        echo "verifier_ablation: $scene: no RGB models for the SIFT forest's rows (scripts/cv_rgb.sh; SIFT_RK, SIFT_TUM)" >&2
        continue
      fi
      flags=${flags//@SIFT@/--sift-model $sift}
    fi
    read -r -a f <<<"$flags"
    SCENE=$scene bash scripts/cross_validate.sh rgbd "$name" -- "${f[@]}" >/dev/null
    out=out/cv
    [ "$scene" = tum ] && out=out/cv/tum
    echo "$scene|$label|$out|$name" >>"$lines"
  done
done
/usr/bin/python3 - "$lines" "$FOLDS" <<'PY' | tee out/cv/ablation.md
import csv, statistics, sys
from collections import defaultdict
lines, folds = sys.argv[1], sys.argv[2].split()
print("| scene | configuration | fold | 5 cm / 5 deg | 2 cm / 2 deg | median cm | wrong | without pose | "
      "refused by the verifier (share / weak / disagree) | refused but right / wrong | inside 95 % | ms |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for l in open(lines):
    scene, label, out, name = l.strip().split("|")
    for fold in folds:
        rows = list(csv.DictReader(open(f"{out}/{name}.{fold}.csv")))
        best = {}
        for c in csv.DictReader(open(f"{out}/{name}.{fold}.candidates.csv")):
            if c["frame"] not in best or float(c["map_share"]) > float(best[c["frame"]]["map_share"]):
                best[c["frame"]] = c
        n = len(rows)
        posed = [(float(r["translation_cm"]), float(r["rotation_deg"])) for r in rows if r["success"] == "1"]
        within = lambda cm, deg: 100.0 * sum(t <= cm and a <= deg for t, a in posed) / n
        wrong = sum(t > 25 or a > 10 for t, a in posed)
        rules = defaultdict(int)
        right = bad = 0
        for r in rows:
            why = r["failure_reason"]
            if r["success"] == "1" or "the verifier:" not in why:
                continue
            rules["share" if "verifier_min_share" in why else "weak" if "verifier_weak_share" in why else "disagree"] += 1
            b = best.get(r["frame"])
            if b:
                t, a = float(b["translation_cm"]), float(b["rotation_deg"])
                right += t <= 5 and a <= 5
                bad += t > 25 or a > 10
        nees = [float(r["nees"]) for r in rows if r["success"] == "1"]
        inside = 100.0 * sum(x <= 12.592 for x in nees) / len(nees) if nees else float("nan")
        med = statistics.median([t for t, _ in posed]) if posed else float("nan")
        ms = statistics.median(float(r["ms_total"]) for r in rows)
        print(f"| {scene} | {label} | {fold} | {within(5, 5):.1f} % | {within(2, 2):.1f} % | {med:.2f} | {wrong} | "
              f"{n - len(posed)} | {rules['share']} / {rules['weak']} / {rules['disagree']} | {right} / {bad} | "
              f"{inside:.1f} % | {ms:.1f} |")
PY
