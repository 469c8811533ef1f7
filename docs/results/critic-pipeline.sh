#!/usr/bin/env bash
# One critic recipe, end to end: the dataset of the raw logs under a configuration, CQL-SAC at the shipped budget,
# the paired probes in both settings (seed 0, trials 0 and 1 of the default worlds), the exam, then the two
# ablations. Every step is resumable: rerun after any stop and it goes on where it was.
#   NAME=tag CONFIG=file.yaml bash docs/results/critic-pipeline.sh     # from the repository root
# Outputs under RUNS: dataset-NAME.npz, vapor-NAME-{none,no-proprio,no-attention}/, eval-NAME-{local,system}/,
# exam-NAME/. LOGS: the raw logs (docs/data.md, "Reproducing the shipped models' data").
set -euo pipefail
: "${NAME:?NAME names the run}" "${CONFIG:?CONFIG is the configuration file of the dataset}"
LOGS=${LOGS:-runs/logs-now}
RUNS=${RUNS:-runs}
UPDATES=${UPDATES:-2000}
THREADS=${THREADS:-2}
data="$RUNS/dataset-$NAME.npz"

[ -f "$data" ] || spot-vapor dataset --logs "$LOGS" --out "$data" --seed 0 --config "$CONFIG"

train() {   # ablation
    local out="$RUNS/vapor-$NAME-$1" resume=()
    [ -f "$out/model.pt" ] && return
    [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    spot-vapor train --dataset "$data" --algo cql-sac --ablation "$1" --out "$out" --updates "$UPDATES" --seed 0 \
        --threads "$THREADS" --no-progress "${resume[@]}"
}

train none
for setting in local system; do
    out="$RUNS/eval-$NAME-$setting"
    [ -f "$out/trials.jsonl" ] && [ -f "$out/table.md" ] && continue
    spot-vapor eval --methods vapor --model "vapor=$RUNS/vapor-$NAME-none/model.pt" --trials 2 \
        --setting "$setting" --workers 2 --seed 0 --out "$out"
done
[ -f "$RUNS/exam-$NAME/exam.json" ] || spot-vapor exam --model "$RUNS/vapor-$NAME-none/model.pt" \
    --situations 10 --seed 0 --out "$RUNS/exam-$NAME"
train no-proprio
train no-attention
