#!/usr/bin/env bash
# Run every fuzz target for SECONDS (default 30) on the nightly toolchain; exit
# non-zero on any crash, panic, hang (10 s per input) or out-of-memory (2 GB).
# CI: `fuzz/run.sh 30`; a campaign: `fuzz/run.sh 3600`.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_PER_TARGET=${1:-30}
TOOLCHAIN=${FUZZ_TOOLCHAIN:-+nightly}
./seed.sh
# no sanitizer (the code has no unsafe); overflow and debug assertions on
FLAGS=(--sanitizer none --debug-assertions)
cargo $TOOLCHAIN fuzz build "${FLAGS[@]}"
status=0
for t in $(cargo $TOOLCHAIN fuzz list); do
    max_len=4096
    case $t in ubx_path|rinex_path) max_len=32768 ;; rinex_obs|rinex_nav) max_len=16384 ;; esac
    echo "== fuzz $t for ${SECONDS_PER_TARGET}s"
    if ! cargo $TOOLCHAIN fuzz run "${FLAGS[@]}" "$t" "corpus/$t" -- \
        -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 -max_len=$max_len \
        -print_final_stats=1 2> "logs-$t.txt"; then
        echo "FAILED: fuzz target $t (artifacts in fuzz/artifacts/$t, log fuzz/logs-$t.txt)"
        tail -40 "logs-$t.txt"
        status=1
    else
        grep -E "stat::number_of_executed_units|cov:" "logs-$t.txt" | tail -2 || true
    fi
done
exit $status
