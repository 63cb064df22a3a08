#!/usr/bin/env bash
# Rerun every study whose numbers the docs publish, after a change to the library
# (any change to src/ftc_pin makes every stored row stale: ftc_pin.studies.provenance).
#
#     bash scripts/rerun_all.sh            # about 3.5 h on 2 cores (the steps' last times: benchmark 98 min, equal params 24, diagnosis 41 + 2 x 12 + 14, performance 21)
#     DRY_RUN=1 bash scripts/rerun_all.sh  # print the commands only
#
# Run from the repository's root, in the environment the README installs. Each
# step's output goes to $LOG (default rerun-out/, out of git); a failed step is
# reported and the others still run. Afterwards, the hand-written prose of
# README.md, CHANGELOG.md and docs/{diagnosis,fair_robots,robot,performance}.md
# must be brought in line with the outputs by hand: only docs/benchmark.md,
# docs/campaigns/*, the generated sections of docs/diagnosis.md and the summary
# block of docs/performance.md are written by the commands themselves.
#
# Order: the benchmark first (its presets feed the diagnosis and the equal-parameters
# study; the campaigns run beside it at a lower priority), then the studies that read
# its output, then the timing benchmarks last, on a machine as quiet as it gets.
set -u
LOG=${LOG:-rerun-out}
[ -n "${DRY_RUN:-}" ] || mkdir -p "$LOG" benchmark-out diagnosis-out
failed=()

step() {  # step NAME COMMAND...: run it (or print it), log it, remember a failure
    local name=$1
    shift
    echo "$(date -u +%H:%M:%S) $name: $*"
    [ -n "${DRY_RUN:-}" ] && return 0
    if ! "$@" >"$LOG/$name.out" 2>&1; then
        failed+=("$name (see $LOG/$name.out)")
    fi
}

campaigns() {
    for c in two_link panda faithful; do
        step "campaign_$c" nice -n 10 ftc-pin campaign "examples/campaign_$c.toml" --out "docs/campaigns/$c"
        step "campaign_${c}_report" nice -n 10 ftc-pin campaign report "docs/campaigns/$c"
    done
}

if [ -n "${DRY_RUN:-}" ]; then
    campaigns
else
    campaigns &
    beside=$!
fi
step benchmark ftc-pin --log benchmark-out/benchmark.log benchmark --doc docs/benchmark.md --out benchmark-out
[ -n "${DRY_RUN:-}" ] || wait "$beside"
step presets cp benchmark-out/presets.json docs/benchmark/presets.json
step bound_shares python scripts/bound_shares.py
step equal_params python scripts/equal_params.py
step diagnosis_mismatch python scripts/diagnosis_mismatch.py --presets docs/benchmark/presets.json \
    --figure docs/diagnosis/mismatch.png --rows diagnosis-out/rows.json
step diagnosis_misses python scripts/diagnosis_mismatch.py --misses diagnosis-out/rows.json
step diagnosis_small python scripts/diagnosis_mismatch.py --presets docs/benchmark/presets.json \
    --hours 0.05 --faults 20 --workers 1
step diagnosis_small_know python scripts/diagnosis_mismatch.py --presets docs/benchmark/presets.json \
    --hours 0.05 --faults 20 --workers 1 --know filter,friction
step diagnosis_study python scripts/diagnosis_study.py
step fair_robots python scripts/fair_robots.py
step digital_twin python scripts/digital_twin.py --out "$LOG/digital_twin"
step performance python benchmarks/run.py --doc docs/performance.md

if [ ${#failed[@]} -gt 0 ]; then
    echo "failed: ${failed[*]}"
    exit 1
fi
echo "$(date -u +%H:%M:%S) done; outputs in $LOG/"
