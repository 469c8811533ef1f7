#!/usr/bin/env bash
# The time-cost critic trained past the shipped budget: resumed from its 2,000-update checkpoint in chunks of STEP
# updates up to UNTIL; after each chunk the model is kept as model-N.pt and probed as in ../critic-pipeline.sh
# (seed 0, trials 0 and 1 of the default worlds, both settings). Resumable: rerun after any stop.
#   bash docs/results/vapor-time-cost/longer.sh          # from the repository root, after pipeline.sh
set -euo pipefail
RUNS=${RUNS:-runs}
THREADS=${THREADS:-2}
STEP=${STEP:-2000}
UNTIL=${UNTIL:-30000}
src="$RUNS/vapor-time-cost-none"
out="$RUNS/vapor-time-cost-long"
data="$RUNS/dataset-time-cost.npz"

mkdir -p "$out"
if [ ! -f "$out/checkpoint.pt" ]; then
    [ -f "$src/model.pt" ] || { echo "$src/model.pt missing: run pipeline.sh first" >&2; exit 1; }
    cp "$src/checkpoint.pt" "$src/metrics.jsonl" "$out/"
fi
for ((n = 2000 + STEP; n <= UNTIL; n += STEP)); do
    model="$out/model-$n.pt"
    if [ ! -f "$model" ]; then
        spot-vapor train --dataset "$data" --algo cql-sac --ablation none --out "$out" --updates "$n" --seed 0 \
            --threads "$THREADS" --no-progress --resume
        cp "$out/model.pt" "$model.tmp" && mv "$model.tmp" "$model"
    fi
    for setting in local system; do
        eval_out="$RUNS/eval-time-cost-$n-$setting"
        [ -f "$eval_out/trials.jsonl" ] && [ -f "$eval_out/table.md" ] && continue
        spot-vapor eval --methods vapor --model "vapor=$model" --trials 2 --setting "$setting" --workers 2 \
            --seed 0 --out "$eval_out"
    done
done
