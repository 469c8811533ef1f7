#!/usr/bin/env bash
# The critic on five times the cost of time (eq. 10, epsilon 0.05: config.yaml), so that standing still loses by
# more than the critic resolves (../vapor-standing), through ../critic-pipeline.sh.
# From the repository root: bash docs/results/vapor-time-cost/pipeline.sh
NAME=time-cost CONFIG=docs/results/vapor-time-cost/config.yaml exec bash docs/results/critic-pipeline.sh
