#!/usr/bin/env bash
# The shipped tuners' training study: 3 training seeds of configs/shipped_pole.yaml, of
# configs/shipped_pole_finetune.yaml (from the first's seed 0) and of configs/shipped_mixed.yaml
# (400,000 env steps each), and the BestFixed searches with the same
# budget (PoleContact, HandGuide, Circle6D), in two lanes side by side on a 2-core machine. The pole
# tuners start at the study's own PoleContact BestFixed (--init-action), so they follow its search.
# Long runs are not tests; this is how models/ and the README's tables are made:
#
#   scripts/ship_study.sh runs/ship            # train and search (hours on 2 cores); resumable
#   python scripts/ship_results.py runs/ship   # evaluate into results/shipped_*.json; fill models/
#
# Rerunning resumes: a finished run is skipped, an interrupted one goes on from its checkpoint
# (train --resume), and a search resumes its SQLite study.
set -uo pipefail
out=${1:-runs/ship}
budget=${BUDGET:-400000}
mkdir -p "$out/logs"

train() {  # train CONFIG SEED NAME [EXTRA ARGS]
    local name=$3
    if [ -f "$out/$name/model.zip" ]; then echo "skip $name (done)"; return 0; fi
    local args=(--config "$1" --seed "$2" --name "$name" --runs-dir "$out" "${@:4}")
    [ -d "$out/$name" ] && args=(--resume "$out/$name")  # an interrupted run goes on from its checkpoint
    jerkadm train "${args[@]}" --total-timesteps "$budget" >>"$out/logs/$name.log" 2>&1
    echo "$name exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
}

search() {  # search ENV NAME
    local name=$2
    if [ -f "$out/$name.json" ]; then echo "skip $name (done)"; return 0; fi
    jerkadm tune-fixed --env "$1" --budget "$budget" --seed 0 --out "$out/$name.json" \
        --storage "sqlite:///$out/$name.db" >"$out/logs/$name.log" 2>&1
    echo "$name exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
}

echo "ship study into $out: commit $(git rev-parse HEAD), budget $budget, start $(date +%T)"
start=(--init-action "$out/bf_pole.json")  # the pole tuners start at this study's BestFixed
(
    train configs/shipped_mixed.yaml 0 mixed_s0
    search jerkadm/HandGuide-v0 bf_handguide
    train configs/shipped_pole.yaml 2 pole_s2 "${start[@]}"
    train configs/shipped_mixed.yaml 2 mixed_s2
) &
(
    search jerkadm/PoleContact-v0 bf_pole
    train configs/shipped_pole.yaml 0 pole_s0 "${start[@]}"
    for s in 0 1 2; do  # the shipped tuner: this study's first stage (seed 0) fine-tuned
        train configs/shipped_pole_finetune.yaml $s pole_finetune_s$s --init-from "$out/pole_s0"
    done
    train configs/shipped_pole.yaml 1 pole_s1 "${start[@]}"
    search jerkadm/Circle6D-v0 bf_circle6d
    train configs/shipped_mixed.yaml 1 mixed_s1
) &
wait
echo "ship study done $(date +%T)"
