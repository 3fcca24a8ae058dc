#!/usr/bin/env bash
# Both scenes' cross-validation folds and test lists side by side, for one or more configurations: the table a
# change of default ships with (docs/results.md, "A verifier that picks or refuses"). Each configuration runs
# scripts/cross_validate.sh on redkitchen and on the TUM scene with FOLDS="A B F test test_far"; the folds choose,
# the test lists are reported. Prints a markdown table per configuration and writes it to out/cv/NAME.table.md.
#   bash scripts/cv_table.sh MODE NAME [btrf_train flags ...] [-- btrf_evaluate flags ...]
#   e.g. bash scripts/cv_table.sh rgbd default
#        bash scripts/cv_table.sh rgbd no_verifier -- --verifier 0
# SCENES="redkitchen tum" and FOLDS="A B F test test_far" by default. The models are cached as cross_validate.sh
# caches them: a first run trains 10 models (about 30 minutes on 2 cores), a rerun with other evaluation flags
# takes a few minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { sed -n '2,12p' "$0"; exit 2; }
mode=$1 name=$2
SCENES=${SCENES:-redkitchen tum}
export FOLDS=${FOLDS:-A B F test test_far}
mkdir -p out/cv
lines=out/cv/$name.lines
: >"$lines"
for scene in $SCENES; do
  SCENE=$scene bash scripts/cross_validate.sh "$@" | tee -a "$lines"
done
/usr/bin/python3 - "$lines" "$name" >"out/cv/$name.table.md" <<'PY'
import re, sys
lines, name = sys.argv[1], sys.argv[2]
pat = re.compile(r"cv (\S+) (\S+) (\S+) (.+?): (\d+) frames, 5 cm / 5 deg ([\d.]+) %, 2 cm / 2 deg ([\d.]+) %, "
                 r"median ([\d.na]+) cm ([\d.na]+) deg, wrong (\d+), without pose (\d+), inside 95 % ([\d.na]+) %, "
                 r"([\d.na]+) ms per frame")
print(f"`{name}`:\n")
print("| scene | frames | n | 5 cm / 5 deg | 2 cm / 2 deg | median | wrong | without pose | inside 95 % | ms |")
print("|---|---|---|---|---|---|---|---|---|---|")
for l in open(lines):
    m = pat.match(l.strip())
    if not m:
        continue
    scene, _, _, label, n, p5, p2, mt, mr, wrong, without, inside, ms = m.groups()
    kind = "fold" if "(" in label else "test list"
    print(f"| {scene} | {label} ({kind}) | {n} | {p5} % | {p2} % | {mt} cm, {mr} deg | {wrong} | {without} | "
          f"{inside} % | {ms} |")
PY
cat "out/cv/$name.table.md"
