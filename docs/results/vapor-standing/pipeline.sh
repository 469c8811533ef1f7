#!/usr/bin/env bash
# The critic on standing-still transitions: the operator logs' dataset with them (learning.dataset.standing_fraction
# 0.05: standing.yaml), CQL-SAC at the shipped budget, the paired probes in both settings, the exam, then the two ablations.
# Every step is resumable: rerun after any stop and it goes on where it was.
#   bash docs/results/vapor-standing/pipeline.sh       # from the repository root, in the project's environment
# LOGS: the raw logs (docs/data.md, "Reproducing the shipped models' data"); RUNS: outputs.
set -euo pipefail
LOGS=${LOGS:-runs/logs-now}
RUNS=${RUNS:-runs}
UPDATES=${UPDATES:-2000}
THREADS=${THREADS:-2}
data="$RUNS/dataset-standing.npz"

[ -f "$data" ] || spot-vapor dataset --logs "$LOGS" --out "$data" --seed 0 \
    --config docs/results/vapor-standing/standing.yaml

train() {   # ablation
    local out="$RUNS/vapor-standing-$1" resume=()
    [ -f "$out/model.pt" ] && return
    [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    spot-vapor train --dataset "$data" --algo cql-sac --ablation "$1" --out "$out" --updates "$UPDATES" --seed 0 \
        --threads "$THREADS" --no-progress "${resume[@]}"
}

train none
for setting in local system; do
    out="$RUNS/eval-standing-$setting"
    [ -f "$out/trials.jsonl" ] && [ -f "$out/table.md" ] && continue
    spot-vapor eval --methods vapor --model "vapor=$RUNS/vapor-standing-none/model.pt" --trials 2 \
        --setting "$setting" --workers 2 --seed 0 --out "$out"
done
[ -f "$RUNS/exam-standing/exam.json" ] || spot-vapor exam --model "$RUNS/vapor-standing-none/model.pt" \
    --situations 10 --seed 0 --out "$RUNS/exam-standing"
train no-proprio
train no-attention
