# The steps the critic scripts share, sourced by critic-pipeline.sh and critic-chunks.sh; each skips what is done.
# train_critic OUT DATA ABLATION UPDATES [ARGS...]: CQL-SAC into OUT up to UPDATES in total, resuming its checkpoint.
# probe_critic MODEL PREFIX: the paired probes (seed 0, trials 0 and 1 of the default worlds) into PREFIX-local and
#   PREFIX-system.
train_critic() {
    local out=$1 data=$2 ablation=$3 updates=$4 resume=()
    shift 4
    [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    spot-vapor train --dataset "$data" --algo cql-sac --ablation "$ablation" --out "$out" --updates "$updates" \
        --seed 0 --threads "${THREADS:-2}" --no-progress "$@" "${resume[@]}"
}

probe_critic() {
    local model=$1 prefix=$2 setting
    for setting in local system; do
        [ -f "$prefix-$setting/trials.jsonl" ] && [ -f "$prefix-$setting/table.md" ] && continue
        spot-vapor eval --methods vapor --model "vapor=$model" --trials 2 --setting "$setting" --workers 2 \
            --seed 0 --out "$prefix-$setting"
    done
}
