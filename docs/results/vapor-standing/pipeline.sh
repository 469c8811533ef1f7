#!/usr/bin/env bash
# The critic on standing-still transitions (learning.dataset.standing_fraction 0.05: standing.yaml), through
# ../critic-pipeline.sh. From the repository root: bash docs/results/vapor-standing/pipeline.sh
NAME=standing CONFIG=docs/results/vapor-standing/standing.yaml exec bash docs/results/critic-pipeline.sh
