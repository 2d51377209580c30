# Sourced by scripts/preference_distill.sh and scripts/preference_constrained.sh (not run by itself).
#
# train_teacher CONFIG NAME [SEED]: train a teacher into $out/NAME (seed 0 by default), logging to
# $out/logs/NAME.log; a finished run is skipped, an interrupted one goes on from its checkpoint.
train_teacher() {
    local config=$1 name=$2 seed=${3:-0}
    if [ -f "$out/$name/model.zip" ]; then echo "skip $name (done)"; return 0; fi
    local args=(--config "$config" --seed "$seed" --name "$name" --runs-dir "$out")
    [ -d "$out/$name" ] && args=(--resume "$out/$name")
    jerkadm train "${args[@]}" >>"$out/logs/$name.log" 2>&1
    echo "$name exit $? at $(date +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
}
