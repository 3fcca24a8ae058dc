#!/usr/bin/env bash
# COLMAP 3.8 (CPU) relocalization baseline on 7-Scenes redkitchen, known-pose map.
#
# Usage: bash scripts/colmap_baseline.sh [split ...]      (splits: interleaved far; default both)
# Env overrides (defaults in brackets):
#   DATA [<repo>/../shared/data/7scenes-redkitchen]  OUT [<repo>/out/colmap]
#   MAX_FEATURES [4096]   SIFT cap per image (default SIFT otherwise)
#   K_MAP [20]            map pairs: each training image with its K_MAP nearest training images
#                         by GT pose (centre distance [m] + viewing angle [deg]/DEG_PER_M)
#   DEG_PER_M [30]
#   RETRIEVAL [vocab]     vocab: vocab-tree retrieval (real);  oracle: K nearest training images
#                         by GT pose (favours COLMAP)
#   NUM_RETR [20]         training images matched per query
#   VOCAB_WORDS [65536]   vocab_tree_builder --num_visual_words (tree built on training images)
#   FROM_STAGE [all]      'retrieval': reuse the split's features/map/vocab tree from a previous
#                         run and redo retrieval, query matching, registration, evaluation
#   RETR_TMP [the split folder]  where the retrieval's scratch copy of the database goes (about 200 MB)
#
# Per split, everything is written to $OUT/<split>/ (fresh every run):
#   database.db (train+test features, map + query matches), train_only.db, images/ (symlinks),
#   known/ (GT text model), tri/ (+tri_txt/) triangulated map, reg/ (+reg_txt/) map+queries,
#   eval.json, per_frame.txt, map_check.json, times.tsv, logs/
set -euo pipefail
export QT_QPA_PLATFORM=offscreen

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
DATA="${DATA:-$REPO/../shared/data/7scenes-redkitchen}"
[[ -d $DATA ]] || { echo "no data folder $DATA (DATA=...)" >&2; exit 1; }
DATA=$(realpath "$DATA")  # the image symlinks need an absolute target
OUT="${OUT:-$REPO/out/colmap}"
MAX_FEATURES="${MAX_FEATURES:-4096}"
K_MAP="${K_MAP:-20}"
DEG_PER_M="${DEG_PER_M:-30}"
RETRIEVAL="${RETRIEVAL:-vocab}"
NUM_RETR="${NUM_RETR:-20}"
VOCAB_WORDS="${VOCAB_WORDS:-65536}"
FROM_STAGE="${FROM_STAGE:-all}"
PY=/usr/bin/python3
EV="$HERE/colmap_eval.py"
NICE=(nice -n 5)
PARAMS=525,525,320,240  # fx,fy,cx,cy: the colour camera, as the RGB-only forest's
CAM=(--ImageReader.single_camera 1 --ImageReader.camera_model PINHOLE
     --ImageReader.camera_params "$PARAMS")

command -v colmap >/dev/null || { echo "colmap missing: apt-get install -y colmap" >&2; exit 1; }

now() { date +%s.%N; }
# timed <key> <logfile> cmd... : runs cmd (niced), appends "<key>\t<seconds>" to times.tsv
timed() {
  local key=$1 log=$2; shift 2
  local t0 t1
  t0=$(now)
  if ! "${NICE[@]}" "$@" >>"$log" 2>&1; then
    echo "FAILED ($key): $* -- see $log" >&2; tail -20 "$log" >&2; exit 1
  fi
  t1=$(now)
  awk -v k="$key" -v a="$t0" -v b="$t1" 'BEGIN { printf "%s\t%.2f\n", k, b - a }' >>"$D/times.tsv"
}
tsum() { awk -F'\t' -v k="$1" '$1==k {s+=$2} END {printf "%.2f", s}' "$D/times.tsv"; }

run_split() {
  local split=$1 train_split test_split
  case $split in
    interleaved) train_split=train.txt; test_split=test.txt ;;
    far) train_split=train_far.txt; test_split=test_far.txt ;;
    *) echo "unknown split $split" >&2; exit 2 ;;
  esac
  D="$OUT/$split"
  local L="$D/logs" f ntest
  if [[ $FROM_STAGE == retrieval ]]; then
    [[ -s "$D/tri/points3D.bin" && -s "$D/database.db" ]] || { echo "no previous run in $D" >&2; exit 1; }
    echo "=== split $split: resuming at retrieval (reusing features, map, vocab tree)"
    # drop query-side results and timings of the previous run; keep map/vocab timings
    $PY - "$D/database.db" "$D/test_list.txt" <<'PYEOF'
import sqlite3, sys
con = sqlite3.connect(sys.argv[1])
test = set(l.strip() for l in open(sys.argv[2]) if l.strip())
ids = [i for (i, n) in con.execute('SELECT image_id, name FROM images') if n in test]
M = 2147483647
for t in ('matches', 'two_view_geometries'):
    pids = [p for (p,) in con.execute('SELECT pair_id FROM %s' % t) if p // M in ids or p % M in ids]
    con.executemany('DELETE FROM %s WHERE pair_id=?' % t, [(p,) for p in pids])
    print('removed %d query pairs from %s' % (len(pids), t))
con.commit()
PYEOF
    rm -rf "$D/reg" "$D/reg_txt" "$D/retr"; mkdir -p "$D/reg" "$D/reg_txt"
    rm -f "$L/retrieval.log" "$L/retr_read.log" "$L/match_query.log" "$L/register.log"
    echo "resumed FROM_STAGE=retrieval on $(date -u +%FT%TZ) (RETRIEVAL=$RETRIEVAL NUM_RETR=$NUM_RETR)" >>"$D/settings.txt"
    awk -F'\t' '$1 !~ /^(retrieval|match_query|register)$/' "$D/times.tsv" >"$D/times.tsv.tmp"
    mv "$D/times.tsv.tmp" "$D/times.tsv"
    ntest=$(wc -l <"$D/test_list.txt")
  else
    rm -rf "$D"; mkdir -p "$D/images" "$D/logs" "$D/known" "$D/tri" "$D/tri_txt" "$D/reg" \
      "$D/reg_txt"
    : >"$D/times.tsv"
    echo "=== split $split  (MAX_FEATURES=$MAX_FEATURES K_MAP=$K_MAP RETRIEVAL=$RETRIEVAL" \
         "NUM_RETR=$NUM_RETR VOCAB_WORDS=$VOCAB_WORDS FROM_STAGE=$FROM_STAGE)"
    {
      echo "split=$split MAX_FEATURES=$MAX_FEATURES K_MAP=$K_MAP DEG_PER_M=$DEG_PER_M"
      echo "RETRIEVAL=$RETRIEVAL NUM_RETR=$NUM_RETR VOCAB_WORDS=$VOCAB_WORDS"
      colmap -h 2>&1 | sed -n 1,2p
    } >"$D/settings.txt"

    # 1. lists + image symlinks
    $PY "$EV" lists --data "$DATA" --train-split "$train_split" --test-split "$test_split" --out "$D"
    while read -r f; do ln -s "$DATA/$f" "$D/images/$f"; done < <(cat "$D/train_list.txt" "$D/test_list.txt")
    ntest=$(wc -l <"$D/test_list.txt")

    # 2. features: training images first (one shared PINHOLE camera), then the queries into the
    #    same camera (existing_camera_id) so query extraction is timed separately.
    local SIFT=(--SiftExtraction.use_gpu 0 --SiftExtraction.max_num_features "$MAX_FEATURES")
    timed extract_train "$L/extract_train.log" colmap feature_extractor \
      --database_path "$D/database.db" --image_path "$D/images" \
      --image_list_path "$D/train_list.txt" "${CAM[@]}" "${SIFT[@]}"
    cp "$D/database.db" "$D/train_only.db"
    local camid
    camid=$($PY -c "import sqlite3,sys; r=sqlite3.connect(sys.argv[1]).execute('select camera_id from cameras').fetchall(); assert len(r)==1, r; print(r[0][0])" "$D/database.db")
    timed extract_test "$L/extract_test.log" colmap feature_extractor \
      --database_path "$D/database.db" --image_path "$D/images" \
      --image_list_path "$D/test_list.txt" "${CAM[@]}" --ImageReader.existing_camera_id "$camid" \
      "${SIFT[@]}"

    # 3. map from known training poses
    $PY "$EV" known-model --data "$DATA" --db "$D/database.db" --train-list "$D/train_list.txt" \
      --params "$PARAMS" --out "$D/known"
    $PY "$EV" pose-pairs --data "$DATA" --from "$D/train_list.txt" --to "$D/train_list.txt" \
      --k "$K_MAP" --deg-per-m "$DEG_PER_M" --out "$D/pairs_map.txt" | tee "$D/pairs_map.info"
    timed match_map "$L/match_map.log" colmap matches_importer --database_path "$D/database.db" \
      --match_list_path "$D/pairs_map.txt" --match_type pairs --SiftMatching.use_gpu 0
    timed triangulate "$L/triangulate.log" colmap point_triangulator \
      --database_path "$D/database.db" --image_path "$D/images" \
      --input_path "$D/known" --output_path "$D/tri"
    colmap model_converter --input_path "$D/tri" --output_path "$D/tri_txt" --output_type TXT
    colmap model_analyzer --path "$D/tri" >"$D/map_stats.txt" 2>&1
    $PY "$EV" check-map --data "$DATA" --model "$D/tri_txt" --train-list "$D/train_list.txt" \
      --json "$D/map_check_tri.json"
  fi

  # 4. query retrieval
  : >"$D/pairs_query.txt"
  if [[ $RETRIEVAL == vocab ]]; then
    # Vocabulary tree trained on the training images only (train_only.db).
    if [[ $FROM_STAGE != retrieval || ! -s "$D/vocab.bin" ]]; then
      timed vocab_build "$L/vocab_build.log" colmap vocab_tree_builder \
        --database_path "$D/train_only.db" --vocab_tree_path "$D/vocab.bin" \
        --num_visual_words "$VOCAB_WORDS"
    fi
    # COLMAP 3.8's vocab_tree_matcher indexes EVERY image of its database, queries included,
    # so its top-N list for a query is full of neighbouring (near-duplicate) test frames.
    # To get the top NUM_RETR *training* images by vocab-tree score, one run on a scratch copy
    # of the DB retrieves a long list (num_images = 1 + NUM_RETR + #queries, enough even if
    # every other query ranks first) and its rank order is recovered: the copy holds empty
    # pre-inserted `matches` rows, so vocab_tree_matcher does no descriptor matching and just
    # records each retrieved pair (in rank order, 1 thread) through an SQLite trigger. The
    # first NUM_RETR training images per query are then matched for real by matches_importer
    # on the main DB. The scratch DB (tens of thousands of tiny commits) goes in RETR_TMP: a tmpfs such as
    # /dev/shm is faster where it has room for it.
    local rdb="${RETR_TMP:-$D}/colmap_retr_${split}_$$.db"  # a copy of the database (about 200 MB)
    $PY "$EV" retr-prep --db "$D/database.db" --queries "$D/test_list.txt" --out "$rdb"
    local nimg; nimg=$(( 1 + NUM_RETR + ntest ))
    timed retrieval "$L/retrieval.log" colmap vocab_tree_matcher \
      --database_path "$rdb" --SiftMatching.use_gpu 0 --SiftMatching.num_threads 1 \
      --VocabTreeMatching.vocab_tree_path "$D/vocab.bin" \
      --VocabTreeMatching.num_images "$nimg" \
      --VocabTreeMatching.match_list_path "$D/test_list.txt"
    $PY "$EV" retr-read --rdb "$rdb" --queries "$D/test_list.txt" --num "$NUM_RETR" \
      --pairs "$D/pairs_query.txt" | tee "$D/retrieval.info"
    rm -f "$rdb" "$rdb-wal" "$rdb-shm"
  elif [[ $RETRIEVAL == oracle ]]; then
    rm -f "$D/retrieval.info"  # a vocabulary-tree run's, when resumed
    $PY "$EV" pose-pairs --data "$DATA" --from "$D/test_list.txt" --to "$D/train_list.txt" \
      --k "$NUM_RETR" --deg-per-m "$DEG_PER_M" --out "$D/pairs_query.txt"
  else
    echo "RETRIEVAL must be vocab or oracle" >&2; exit 2
  fi
  echo "query pairs: $(wc -l <"$D/pairs_query.txt") for $ntest queries"

  # 5. match + register the queries (image_registrator = absolute pose + pose-only refinement
  #    of each query; no triangulation, no bundle adjustment in COLMAP 3.8)
  timed match_query "$L/match_query.log" colmap matches_importer --database_path "$D/database.db" \
    --match_list_path "$D/pairs_query.txt" --match_type pairs --SiftMatching.use_gpu 0
  timed register "$L/register.log" colmap image_registrator --database_path "$D/database.db" \
    --input_path "$D/tri" --output_path "$D/reg"
  colmap model_converter --input_path "$D/reg" --output_path "$D/reg_txt" --output_type TXT
  $PY "$EV" check-map --data "$DATA" --model "$D/reg_txt" --train-list "$D/train_list.txt" \
    --json "$D/map_check.json"
  cmp -s "$D/tri_txt/points3D.txt" "$D/reg_txt/points3D.txt" \
    && echo "points3D xyz unchanged by registration: (file identical)" \
    || echo "note: points3D.txt differs after registration (query observations added to tracks)"
  $PY "$EV" eval --data "$DATA" --model "$D/reg_txt" --test-list "$D/test_list.txt" \
    --json "$D/eval.json" --per-frame "$D/per_frame.txt"

  # timing summary
  {
    local te tr tm tg
    te=$(tsum extract_test); tr=$(tsum retrieval); tm=$(tsum match_query); tg=$(tsum register)
    echo "extract_train_s $(tsum extract_train)"
    echo "match_map_s $(tsum match_map)"
    echo "triangulate_s $(tsum triangulate)"
    echo "vocab_build_s $(tsum vocab_build)"
    echo "extract_test_s $te"
    echo "retrieval_s $tr"
    echo "match_query_s $tm"
    echo "register_s $tg"
    awk -v a="$te" -v b="$tm" -v c="$tg" -v n="$ntest" 'BEGIN { printf "per_query_s_excl_retrieval %.3f\n", (a + b + c) / n }'
    awk -v a="$te" -v r="$tr" -v b="$tm" -v c="$tg" -v n="$ntest" 'BEGIN { printf "per_query_s_incl_retrieval %.3f\n", (a + r + b + c) / n }'
  } | tee "$D/time_summary.txt"
}

splits=("$@")
[[ ${#splits[@]} -gt 0 ]] || splits=(interleaved far)
mkdir -p "$OUT"
for s in "${splits[@]}"; do run_split "$s"; done
