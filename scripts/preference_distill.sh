#!/usr/bin/env bash
# The preference-conditioned pole tuner, distilled from one teacher per trade-off w: the seven
# teachers (configs/preference_teachers/wW.yaml, in two lanes on 2 cores), their calibration on the
# VALIDATION seeds, then jerkadm distill with seeds 0-2, then the comparison with the BestFixed
# searched at each w (results/preference_bf/) on the EVAL seeds. Long runs are not tests; this is
# how results/preference_calibration.json and results/preference_distill_pole.json are made:
#
#   scripts/preference_distill.sh runs/pref     # about 70 minutes on 2 cores; a finished run is skipped
set -uo pipefail
out=${1:-runs/pref}
mkdir -p "$out/logs"

. "$(dirname "$0")/preference_teachers.sh"
train() { train_teacher "configs/preference_teachers/w$1.yaml" "pt_w$1"; }  # train W (or the name of a config in configs/preference_teachers/ after its "w")

(train 0; train 0.5; train 1; train 0.6; train 0.65) &
(train 0.25; train 0.75; train 0.4; train 0.5_from_bf0.75) &
wait
all=(0 0.25 0.4 0.5 0.6 0.75 1)
tw=(); teachers=()
for w in "${all[@]}"; do tw+=("$w=$out/pt_w$w"); teachers+=(--teacher "jerkadm/PoleContact-v0@$w=$out/pt_w$w"); done
# the calibration (the teacher at 0.65 too; the second one at 0.5 apart, as results/preference_calibration.json's other_teachers)
python scripts/preference_distill.py --calibrate --seeds validation --teachers "${tw[@]}" "0.65=$out/pt_w0.65" \
    --name preference_calibration
python scripts/preference_distill.py --calibrate --seeds validation --teachers "0.5=$out/pt_w0.5_from_bf0.75" \
    --weights 0.5 --name preference_calibration_w0.5_from_bf0.75
for s in 0 1 2; do
    [ -f "$out/preference_s$s/model.zip" ] && continue
    jerkadm distill --config configs/distill_preference_pole.yaml --seed "$s" "${teachers[@]}" \
        --out "$out/preference_s$s" >>"$out/logs/preference_s$s.log" 2>&1
    echo "preference_s$s exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
done
front=(); for w in 0 0.25 0.5 0.75 1; do front+=("$w=$out/pt_w$w"); done
python scripts/preference_distill.py --seeds eval --teachers "${front[@]}" \
    --students "$out"/preference_s{0,1,2} --name preference_distill_pole
