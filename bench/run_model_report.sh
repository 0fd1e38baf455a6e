#!/usr/bin/env bash
# Reproduce bench/REPORT_models.md (CPU). Usage: bash bench/run_model_report.sh [WORK=/tmp/model-report]
# Stages: data (synth -> curate -> split), train (tiny, semantic), score (model + baselines),
# density (levels 1/2/3), mainbones (GT main bones -> aux F1), ablation (dfs, semantic-bfs at the
# main run's budget; semantic is the main run), real (corpus GLBs), labeler.
set -euo pipefail
W=${1:-/tmp/model-report}
N=${N:-2000}; STEPS=${STEPS:-1200}; ABL_STEPS=${ABL_STEPS:-$STEPS}
# One set of optimisation settings for every run (the ablation compares tokenizers at equal budget).
TRAIN_FLAGS=(--config tiny --batch-size 8 --lr 2e-3 --warmup 100 --rotate 0 --ckpt-every 200 --device cpu)
# Generation is the slow part on a CPU: the model is scored on the first LIMIT test assets
# (the baselines on all, and on the same subset by bench/model_report_extras.py subset).
LIMIT=${LIMIT:-64}; LIMIT_D=${LIMIT_D:-16}; LIMIT_M=${LIMIT_M:-32}; LIMIT_A=${LIMIT_A:-32}
export OMP_NUM_THREADS=${THREADS:-2}
mkdir -p "$W"
stage() { [[ " ${STAGES:-data train score density mainbones ablation real labeler} " == *" $1 "* ]]; }
score() {  # score PREDS_NAME [DATA]: per-asset results and bootstrap CIs into W/scores/
  rigbench score "$W/preds/$1" --gt "${2:-$W/out}" --split test --out "$W/scores/$1.parquet" --bootstrap 200
}

if stage data; then
  rigbench synth "$W/raw" --n "$N" --seed 0 --formats glb --posed 0
  rigbench curate "$W/raw" "$W/out" --workers 2 --points 2048
  rigbench split "$W/out" --stratify --test 0.1
fi
if stage train; then
  rigbench train "$W/out" --tokenizer semantic --steps "$STEPS" "${TRAIN_FLAGS[@]}" --out "$W/runs/semantic"
fi
if stage score; then
  rigbench baseline retrieval "$W/out" --out "$W/preds/retrieval"
  rigbench baseline centroid "$W/out" --out "$W/preds/centroid"
  rigbench predict "$W/runs/semantic" "$W/out" --split test --greedy --limit "$LIMIT" --out "$W/preds/tiny-semantic" --overwrite --device cpu
  rigbench predict "$W/runs/semantic" "$W/out" --split test --greedy --limit "$LIMIT" --constrain-density \
    --out "$W/preds/tiny-semantic-cd" --overwrite --device cpu
  for m in retrieval centroid tiny-semantic tiny-semantic-cd; do score "$m"; done
  python bench/model_report_extras.py subset "$W/out" "$W/preds/tiny-semantic" "$W/scores/"{tiny-semantic,tiny-semantic-cd,retrieval,centroid}.parquet
fi
if stage density; then
  for d in 1 2 3; do
    rigbench predict "$W/runs/semantic" "$W/out" --split test --greedy --density "$d" --limit "$LIMIT_D" \
      --out "$W/preds/density-$d" --overwrite --device cpu
    rigbench predict "$W/runs/semantic" "$W/out" --split test --greedy --density "$d" --limit "$LIMIT_D" \
      --constrain-density --out "$W/preds/density-cd-$d" --overwrite --device cpu
  done
  python bench/model_report_extras.py density "$W/out" "$W/preds/density-"{1,2,3} "$W/preds/density-cd-"{1,2,3}
fi
if stage mainbones; then
  rigbench predict "$W/runs/semantic" "$W/out" --split test --greedy --cls humanoid-aux --main-bones gt \
    --limit "$LIMIT_M" --out "$W/preds/mainbones" --overwrite --device cpu
  python bench/model_report_extras.py mainbones "$W/out" "$W/preds/mainbones"
fi
if stage ablation; then
  for t in ${ABL_TOKS:-dfs semantic-bfs}; do  # ABL_TOKS=dfs: one scheme
    rigbench train "$W/out" --tokenizer "$t" --steps "$ABL_STEPS" "${TRAIN_FLAGS[@]}" --out "$W/runs/abl-$t"
    rigbench predict "$W/runs/abl-$t" "$W/out" --split test --greedy --limit "$LIMIT_A" --out "$W/preds/abl-$t" --overwrite --device cpu
    score "abl-$t"
  done
  python bench/model_report_extras.py subset "$W/out" "$W/preds/abl-dfs" "$W/scores/"{tiny-semantic,abl-dfs,abl-semantic-bfs,retrieval}.parquet
fi
if stage real; then  # the Quaternius GLBs of the shared corpus
  rigbench curate ../shared/corpus/quaternius-glb "$W/real" --workers 2 --points 2048
  rigbench split "$W/real" --test 0.8
  rigbench predict "$W/runs/semantic" "$W/real" --split test --greedy --out "$W/preds/real-tiny" --overwrite --device cpu
  rigbench baseline centroid "$W/real" --out "$W/preds/real-centroid"
  rigbench baseline retrieval "$W/real" --out "$W/preds/real-retrieval"
  for m in real-tiny real-centroid real-retrieval; do score "$m" "$W/real"; done
fi
if stage labeler; then
  python bench/bench_labeler.py --n-train 1000 --steps 1200 --real ../shared/corpus/quaternius-glb --out "$W/runs/labeler"
fi
