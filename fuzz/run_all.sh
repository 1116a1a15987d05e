#!/usr/bin/env bash
# Run every fuzz target for DURATION seconds, one after the other (one core), and
# fail on any finding: a new exception other than a KinoreachError, a NaN result, a
# hang (> TIMEOUT s for one input), more than 2 GB of memory, or a native crash.
#
#   fuzz/run_all.sh DURATION [TARGET...]      (default: every target)
#
# Environment: FUZZ_TIMEOUT (s per input, default 10), FUZZ_OUT (where the working
# corpus, the logs and the findings go; default a fresh temporary directory), and
# FUZZ_CORPUS_KEEP=1 to copy the inputs found back into fuzz/corpus/<target>/ (then
# review and commit the few that matter; libFuzzer's -merge=1 keeps the corpus small).
set -uo pipefail
cd "$(dirname "$0")"
duration="${1:?usage: fuzz/run_all.sh DURATION [TARGET...]}"
shift
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(problem problem_bytes waypoints urdf trajectory)
timeout_s="${FUZZ_TIMEOUT:-10}"
out="${FUZZ_OUT:-$(mktemp -d -t kinoreach-fuzz-XXXXXX)}"
mkdir -p "$out"
export KINOREACH_FUZZ_FINDINGS="$out/findings"
python="${PYTHON:-python}"
status=0
summary=()
for t in "${targets[@]}"; do
    work="$out/corpus/$t"
    mkdir -p "$work" "$KINOREACH_FUZZ_FINDINGS/$t"
    cp corpus/"$t"/* "$work"/
    log="$out/$t.log"
    # every input is written here first (memory, if any: one small write per input)
    shm=/dev/shm; [ -w "$shm" ] || shm="$out"
    export KINOREACH_FUZZ_LAST="$shm/kinoreach-fuzz-last-$$-$t"
    KINOREACH_FUZZ_WORKDIR="$(mktemp -d "$shm/kinoreach-fuzz-work-XXXXXX")"
    export KINOREACH_FUZZ_WORKDIR
    echo "=== fuzz $t for ${duration}s (log: $log)"
    # the seeds first (-runs over the corpus is part of every start), then mutation;
    # a hard wall-clock stop a minute past the budget in case libFuzzer itself hangs
    # FUZZ_RUNS: a fixed number of runs from a fixed seed (FUZZ_SEED, default 1), so a
    # run is reproducible (CI); otherwise DURATION seconds from a random seed
    if [ -n "${FUZZ_RUNS:-}" ]; then
        budget=(-runs="$FUZZ_RUNS" -seed="${FUZZ_SEED:-1}")
    else
        budget=(-max_total_time="$duration")
    fi
    timeout --signal=INT "$((duration + 60))" "$python" "fuzz_$t.py" "$work" \
        "${budget[@]}" -timeout="$timeout_s" -rss_limit_mb=2048 \
        -max_len=8192 -print_final_stats=1 \
        -artifact_prefix="$KINOREACH_FUZZ_FINDINGS/$t/" >"$log" 2>&1
    rc=$?
    if [ "$rc" -ne 0 ] && [ -f "$KINOREACH_FUZZ_LAST" ]; then
        # a native crash or a kill: the input running then is the reproducer
        cp "$KINOREACH_FUZZ_LAST" "$KINOREACH_FUZZ_FINDINGS/$t/crash-last-input"
        echo "exit $rc: the input running then is $KINOREACH_FUZZ_FINDINGS/$t/crash-last-input"
    fi
    rm -f "$KINOREACH_FUZZ_LAST"
    rm -rf "$KINOREACH_FUZZ_WORKDIR"
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
    if [ -z "$runs" ]; then  # no final stats (a crash): the last status line's count
        runs=$(grep -oE '^#[0-9]+' "$log" | tail -1 | tr -d '#')
        rate=$(grep -oE 'exec/s: [0-9]+' "$log" | tail -1 | sed 's/exec.s: //')
    fi
    done_line=$(grep -E '^#[0-9]+[[:space:]]+DONE' "$log" | tail -1)
    findings=$(find "$KINOREACH_FUZZ_FINDINGS/$t" -type f ! -name '*.txt' | wc -l)
    known=$(grep -c '^KNOWN FINDING' "$log")
    echo "$done_line"
    grep -E '^(NEW|KNOWN) FINDING|^==[0-9]+== ERROR|^ALARM|out-of-memory' "$log" | head -20
    line="$t: ${runs:-0} executions, ${rate:-0} exec/s, exit $rc, new findings $findings, known $known"
    echo "$line"
    summary+=("$line")
    if [ "$rc" -ne 0 ] || [ "$findings" -ne 0 ] || [ "${runs:-0}" -eq 0 ]; then
        status=1
        for txt in "$KINOREACH_FUZZ_FINDINGS/$t"/*.txt; do  # each new finding's first lines
            [ -f "$txt" ] && { echo "--- ${txt%.txt}"; head -3 "$txt"; }
        done
        grep -v -E 'REDUCE|NEW  |pulse|^INFO: Instrumenting' "$log" | tail -15
    fi
    if [ "${FUZZ_CORPUS_KEEP:-0}" = 1 ]; then
        cp -n "$work"/* corpus/"$t"/
    fi
done
echo "=== fuzz summary (findings under $KINOREACH_FUZZ_FINDINGS)"
printf '%s\n' "${summary[@]}"
exit $status
