#!/usr/bin/env bash
# The time-cost critic trained past the shipped budget: resumed from its 2,000-update checkpoint in chunks of 2,000
# updates, each chunk's model probed, through ../critic-chunks.sh. Resumable: rerun after any stop.
#   bash docs/results/vapor-time-cost/longer.sh          # from the repository root, after pipeline.sh
NAME=time-cost-long DATA=${RUNS:-runs}/dataset-time-cost.npz FROM=${RUNS:-runs}/vapor-time-cost-none FROM_UPDATES=2000 \
    exec bash docs/results/critic-chunks.sh
