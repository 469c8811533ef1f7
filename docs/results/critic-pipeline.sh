#!/usr/bin/env bash
# One critic recipe, end to end: the dataset of the raw logs under a configuration, CQL-SAC at the shipped budget,
# the paired probes in both settings (seed 0, trials 0 and 1 of the default worlds), the exam, then the two
# ablations. Every step is resumable: rerun after any stop and it goes on where it was.
#   NAME=tag CONFIG=file.yaml bash docs/results/critic-pipeline.sh     # from the repository root
# Outputs under RUNS: dataset-NAME.npz, vapor-NAME-{none,no-proprio,no-attention}/, eval-NAME-{local,system}/,
# exam-NAME/. LOGS: the raw logs (docs/data.md, "Reproducing the shipped models' data").
set -euo pipefail
: "${NAME:?NAME names the run}" "${CONFIG:?CONFIG is the configuration file of the dataset}"
source "$(dirname "$0")/critic-steps.sh"
LOGS=${LOGS:-runs/logs-now}
RUNS=${RUNS:-runs}
UPDATES=${UPDATES:-2000}
data="$RUNS/dataset-$NAME.npz"

[ -f "$data" ] || spot-vapor dataset --logs "$LOGS" --out "$data" --seed 0 --config "$CONFIG"

train() {   # ablation
    [ -f "$RUNS/vapor-$NAME-$1/model.pt" ] || train_critic "$RUNS/vapor-$NAME-$1" "$data" "$1" "$UPDATES"
}

train none
probe_critic "$RUNS/vapor-$NAME-none/model.pt" "$RUNS/eval-$NAME"
[ -f "$RUNS/exam-$NAME/exam.json" ] || spot-vapor exam --model "$RUNS/vapor-$NAME-none/model.pt" \
    --situations 10 --seed 0 --out "$RUNS/exam-$NAME"
train no-proprio
train no-attention
