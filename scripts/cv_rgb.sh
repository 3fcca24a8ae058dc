#!/usr/bin/env bash
# The RGB-only cross-validation of docs/rgb_only.md ("Label refinement, point map and time"): the interleaved folds
# A and B of scripts/cross_validate.sh (training frames only) with MODE rgb, outputs in out/cv_rgb/.
#   bash scripts/cv_rgb.sh NAME [btrf_train flags ...] [-- btrf_evaluate flags ...]
#   e.g. bash scripts/cv_rgb.sh default; bash scripts/cv_rgb.sh no_refinement --triangulate 0
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { sed -n '2,5p' "$0"; exit 2; }
FOLDS=${FOLDS:-A B} CV_OUT=${CV_OUT:-out/cv_rgb} exec bash scripts/cross_validate.sh rgb "$@"
