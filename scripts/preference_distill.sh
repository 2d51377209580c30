#!/usr/bin/env bash
# The preference-conditioned pole tuner, distilled from one teacher per trade-off w: the five
# teachers (configs/preference_teachers/wW.yaml, two at a time on 2 cores), then jerkadm distill
# with seeds 0-2, then the comparison with the BestFixed searched at each w (results/preference_bf/)
# on the VALIDATION and then the EVAL seeds. Long runs are not tests; this is how
# results/preference_distill_pole.json is made:
#
#   scripts/preference_distill.sh runs/pref     # about 60 minutes on 2 cores; a finished run is skipped
set -uo pipefail
out=${1:-runs/pref}
mkdir -p "$out/logs"

train() {  # train W
    local name=pt_w$1
    if [ -f "$out/$name/model.zip" ]; then echo "skip $name (done)"; return 0; fi
    local args=(--config "configs/preference_teachers/w$1.yaml" --seed 0 --name "$name" --runs-dir "$out")
    [ -d "$out/$name" ] && args=(--resume "$out/$name")  # an interrupted run goes on from its checkpoint
    jerkadm train "${args[@]}" >>"$out/logs/$name.log" 2>&1
    echo "$name exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
}

(train 0; train 0.5; train 1) &
(train 0.25; train 0.75) &
wait
teachers=()
for w in 0 0.25 0.5 0.75 1; do teachers+=(--teacher "jerkadm/PoleContact-v0@$w=$out/pt_w$w"); done
for s in 0 1 2; do
    [ -f "$out/preference_s$s/model.zip" ] && continue
    jerkadm distill --config configs/distill_preference_pole.yaml --seed "$s" "${teachers[@]}" \
        --out "$out/preference_s$s" >>"$out/logs/preference_s$s.log" 2>&1
    echo "preference_s$s exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
done
tw=(); for w in 0 0.25 0.5 0.75 1; do tw+=("$w=$out/pt_w$w"); done
python scripts/preference_distill.py --seeds validation --teachers "${tw[@]}" \
    --students "$out"/preference_s{0,1,2} --name preference_distill_pole_validation
python scripts/preference_distill.py --seeds eval --teachers "${tw[@]}" \
    --students "$out"/preference_s{0,1,2} --name preference_distill_pole
