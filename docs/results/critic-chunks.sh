#!/usr/bin/env bash
# One CQL-SAC critic trained in chunks of STEP updates up to UNTIL, each chunk's model kept as model-N.pt and probed
# as critic-pipeline.sh probes (seed 0, trials 0 and 1 of the default worlds, both settings). Resumable: rerun
# after any stop and it goes on where it was.
#   NAME=tag DATA=dataset.npz [CONFIG=train.yaml] [FROM=run-dir] bash docs/results/critic-chunks.sh
# FROM: a finished run whose checkpoint and metrics this one starts from (its updates must be below the first
# chunk's). Outputs under RUNS: vapor-NAME/ (checkpoint, metrics, model-N.pt), eval-NAME-N-{local,system}/.
set -euo pipefail
: "${NAME:?NAME names the run}" "${DATA:?DATA is the dataset}"
source "$(dirname "$0")/critic-steps.sh"
RUNS=${RUNS:-runs}
STEP=${STEP:-2000}
UNTIL=${UNTIL:-30000}
CONFIG=${CONFIG:-configs/default.yaml}
out="$RUNS/vapor-$NAME"

mkdir -p "$out"
start=0
if [ -n "${FROM:-}" ]; then
    [ -f "$FROM/checkpoint.pt" ] || { echo "$FROM/checkpoint.pt missing" >&2; exit 1; }
    [ -f "$out/checkpoint.pt" ] || cp "$FROM/checkpoint.pt" "$FROM/metrics.jsonl" "$out/"
    start=${FROM_UPDATES:?FROM_UPDATES: the updates of FROM}
fi
for ((n = start + STEP; n <= UNTIL; n += STEP)); do
    model="$out/model-$n.pt"
    if [ ! -f "$model" ]; then
        train_critic "$out" "$DATA" none "$n" --config "$CONFIG"
        cp "$out/model.pt" "$model.tmp" && mv "$model.tmp" "$model"
    fi
    probe_critic "$model" "$RUNS/eval-$NAME-$n"
done
