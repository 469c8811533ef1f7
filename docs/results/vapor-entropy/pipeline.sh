#!/usr/bin/env bash
# CQL-SAC on the time-cost dataset with the policy's entropy target at 0 (config.yaml), in chunks of 2,000 updates,
# each chunk's model probed, through ../critic-chunks.sh. Resumable: rerun after any stop.
#   bash docs/results/vapor-entropy/pipeline.sh         # from the repository root, after ../vapor-time-cost/pipeline.sh
NAME=entropy DATA=${RUNS:-runs}/dataset-time-cost.npz CONFIG=docs/results/vapor-entropy/config.yaml \
    exec bash docs/results/critic-chunks.sh
