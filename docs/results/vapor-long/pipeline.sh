#!/usr/bin/env bash
# The long-trained critic: collect (operator, near misses, wanderer), build the dataset, train CQL-SAC with
# checkpoints. Every step is resumable: rerun this script after any stop and it goes on where it was.
#   bash docs/results/vapor-long/pipeline.sh            # from the repository root, in the project's environment
# RUNS (default runs/) holds the raw logs, the dataset and the training runs; UPDATES the training length.
set -euo pipefail
RUNS=${RUNS:-runs}
UPDATES=${UPDATES:-50000}
THREADS=${THREADS:-1}
mkdir -p "$RUNS"

collect() {   # name, then collect's arguments; a finished collection is skipped, a cut one resumes
    local name=$1; shift
    if [ -f "$RUNS/collect-$name/.done" ]; then return; fi
    spot-vapor collect --minutes 2 --out "$RUNS/collect-$name" "$@"
    touch "$RUNS/collect-$name/.done"
}

# The shipped set's driving (docs/data.md): the skilled operator, then its near misses at trunks ...
collect im1 --worlds 24 --seed 1 --driver operator &
collect im2 --worlds 24 --seed 2 --driver operator
wait
collect im3 --worlds 12 --seed 3 --driver operator &
collect imnm4 --worlds 18 --seed 4 --driver operator --near-misses 0.5
wait
collect imnm5 --worlds 18 --seed 5 --driver operator --near-misses 0.5 &
# ... and the random wanderer, whose waypoints lie near each world's route through its vegetation: pushing
# through grass, bushes and vines in both motion planes, with whatever comes of it.
collect wander6 --worlds 24 --seed 6 --driver wander
wait

if [ ! -f "$RUNS/dataset-long.npz" ]; then
    rm -rf "$RUNS/collect-long" && mkdir -p "$RUNS/collect-long"
    for d in im1 im2 im3 imnm4 imnm5 wander6; do
        for f in "$RUNS/collect-$d"/*.vlog; do ln -s "$(realpath "$f")" "$RUNS/collect-long/$d-$(basename "$f")"; done
    done
    spot-vapor dataset --logs "$RUNS/collect-long" --out "$RUNS/dataset-long.npz" --seed 0
fi

# The three Table I critics, the same data and budget: the full model and the paper's two ablations.
for ablation in none no-proprio no-attention; do
    out="$RUNS/vapor-long-$ablation"
    resume=()
    if [ -f "$out/checkpoint.pt" ]; then resume=(--resume); fi
    spot-vapor train --dataset "$RUNS/dataset-long.npz" --algo cql-sac --ablation "$ablation" --out "$out" \
        --updates "$UPDATES" --seed 0 --threads "$THREADS" --no-progress "${resume[@]}"
done
