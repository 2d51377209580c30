#!/usr/bin/env bash
# The preference-conditioned pole tuner from constrained teachers (round 13): the four constrained
# teachers (configs/preference_teachers/cW.yaml, side by side on 2 cores; then two more at 0.75), their calibration on the
# VALIDATION seeds beside the linear teachers, jerkadm distill with seeds 0-2
# (configs/distill_preference_constrained.yaml, the w = 1 teacher from results/preference_runs/), then
# the comparison with the BestFixed searched at each w on the EVAL seeds. Long runs are not tests; this
# is how results/preference_constrained_calibration.json and results/preference_constrained_pole.json
# are made:
#
#   scripts/preference_constrained.sh runs/prefc    # about 2 hours on 2 cores; a finished run is skipped
set -uo pipefail
out=${1:-runs/prefc}
mkdir -p "$out/logs"

. "$(dirname "$0")/preference_teachers.sh"
train() { train_teacher "configs/preference_teachers/c$1.yaml" "pc_w$1"; }  # train W: configs/preference_teachers/cW.yaml

for w in 0 0.25 0.5 0.75; do train "$w" & done
wait
train 0.75_vibration & train 0.75_local &
wait
train 0.25_fast
linear=results/preference_runs
python scripts/preference_distill.py --calibrate --seeds validation \
    --teachers 0="$out/pc_w0" 0.25="$out/pc_w0.25" 0.5="$out/pc_w0.5" 0.75="$out/pc_w0.75" 1="$linear/pt_w1" \
    --name preference_constrained_calibration
python scripts/preference_distill.py --calibrate --seeds validation --teachers 0="$out/pc_w0" 0.25="$out/pc_w0.25_fast" \
    --weights 0.25 --name preference_constrained_calibration_w0.25_fast
for v in vibration local; do
    python scripts/preference_distill.py --calibrate --seeds validation --teachers 0.75="$out/pc_w0.75_$v" \
        --weights 0.75 --name "preference_constrained_calibration_w0.75_$v"
done
# each w's teacher as the calibration chose it (configs/distill_preference_constrained.yaml): at 0.25 the one at 0
teachers=(); front=()
for key in 0=pc_w0 0.25=pc_w0 0.5=pc_w0.5 0.75=pc_w0.75; do
    teachers+=(--teacher "jerkadm/PoleContact-v0@${key%%=*}=$out/${key#*=}"); front+=("${key%%=*}=$out/${key#*=}")
done
teachers+=(--teacher "jerkadm/PoleContact-v0@1=$linear/pt_w1"); front+=("1=$linear/pt_w1")
for s in 0 1 2; do
    [ -f "$out/preference_c$s/model.zip" ] && continue
    jerkadm distill --config configs/distill_preference_constrained.yaml --seed "$s" "${teachers[@]}" \
        --out "$out/preference_c$s" >>"$out/logs/preference_c$s.log" 2>&1
    echo "preference_c$s exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
done
python scripts/preference_distill.py --seeds eval --teachers "${front[@]}" \
    --students "$out"/preference_c{0,1,2} --name preference_constrained_pole
# the whole stack again with training seed 1 (the teachers at 0 and 0.5, round 12's at 1; the one at 0.75 of seed 0)
for w in 0 0.5; do train_teacher "configs/preference_teachers/c$w.yaml" "pc_w${w}_s1" 1 & done
wait
python scripts/preference_distill.py --calibrate --seeds validation --teachers 0="$out/pc_w0_s1" 0.5="$out/pc_w0.5_s1" \
    --weights 0 0.25 0.5 --name preference_constrained_calibration_s1
[ -f "$out/preference_cstack_s1/model.zip" ] || jerkadm distill --config configs/distill_preference_constrained.yaml \
    --seed 1 --teacher "jerkadm/PoleContact-v0@0=$out/pc_w0_s1" --teacher "jerkadm/PoleContact-v0@0.25=$out/pc_w0_s1" \
    --teacher "jerkadm/PoleContact-v0@0.5=$out/pc_w0.5_s1" --teacher "jerkadm/PoleContact-v0@0.75=$out/pc_w0.75" \
    --teacher "jerkadm/PoleContact-v0@1=$linear/pt_w1_s1" --out "$out/preference_cstack_s1" >>"$out/logs/cstack_s1.log" 2>&1
python scripts/preference_distill.py --seeds eval --teachers 0="$out/pc_w0_s1" 0.25="$out/pc_w0_s1" \
    0.5="$out/pc_w0.5_s1" 0.75="$out/pc_w0.75" 1="$linear/pt_w1_s1" --students "$out/preference_cstack_s1" \
    --name preference_constrained_stack_s1
# round 14: a local teacher at 0, and three more at 0.75 fine-tuned from trained teachers (init_from), each
# calibrated alone on the VALIDATION seeds (none changed the calibration's choice: see docs/studies.md)
train 0_local & train 0.75_from_c0.5 &
wait
train 0.75_from_w1 & train 0.75_from_c0.5_tight &
wait
python scripts/preference_distill.py --calibrate --seeds validation --teachers 0="$out/pc_w0_local" --weights 0 \
    --name preference_constrained_calibration_w0_local
for v in from_c0.5 from_w1 from_c0.5_tight; do
    python scripts/preference_distill.py --calibrate --seeds validation --teachers 0.75="$out/pc_w0.75_$v" \
        --weights 0.75 --name "preference_constrained_calibration_w0.75_$v"
done
