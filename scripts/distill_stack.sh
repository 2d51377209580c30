#!/usr/bin/env bash
# The distilled general tuner with every teacher of its own training seed (the whole stack), seeds
# 0-2: the pole's and the circle's tuners of seed S (configs/shipped_pole.yaml, shipped_circle.yaml,
# trained here in two lanes side by side), the PPO general tuner's seed S (models/mixed for 0,
# results/ship_runs/mixed_sS for 1 and 2), then jerkadm distill with seed S; seed 0 is models/general.
# Long runs are not tests; this is how results/general_full_stack.json is made:
#
#   scripts/distill_stack.sh runs/stack     # about 40 minutes on 2 cores; a finished run is skipped
#   python scripts/ship_results.py evaluate runs/stack --tasks general --no-ood --out results/general_full_stack.json
set -uo pipefail
out=${1:-runs/stack}
mkdir -p "$out/logs"

train() {  # train CONFIG SEED NAME
    if [ -f "$out/$3/model.zip" ]; then echo "skip $3 (done)"; return 0; fi
    local args=(--config "$1" --seed "$2" --name "$3" --runs-dir "$out")
    [ -d "$out/$3" ] && args=(--resume "$out/$3")  # an interrupted run goes on from its checkpoint
    jerkadm train "${args[@]}" >>"$out/logs/$3.log" 2>&1
    echo "$3 exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
}

(train configs/shipped_pole.yaml 1 pole_s1; train configs/shipped_pole.yaml 2 pole_s2) &
(train configs/shipped_circle.yaml 1 circle_s1; train configs/shipped_circle.yaml 2 circle_s2) &
wait
for t in PoleContact:pole HandGuide:handguide Circle6D:circle6d; do
    cp "models/general/best_fixed_${t%%:*}-v0.json" "$out/bf_${t##*:}.json"
done
[ -f "$out/general_s0/model.zip" ] || { rm -rf "$out/general_s0"; cp -r models/general "$out/general_s0"; }
for s in 1 2; do
    [ -f "$out/general_s$s/model.zip" ] && continue
    jerkadm distill --config configs/distill_general.yaml --seed "$s" \
        --teacher "jerkadm/PoleContact-v0=$out/pole_s$s" \
        --teacher "jerkadm/HandGuide-v0=results/ship_runs/mixed_s$s" \
        --teacher "jerkadm/Circle6D-v0=$out/circle_s$s" \
        --out "$out/general_s$s" >>"$out/logs/general_s$s.log" 2>&1
    echo "general_s$s exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
done
