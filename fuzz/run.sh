#!/usr/bin/env bash
# Run every fuzz target for SECONDS (default 30) on the nightly toolchain; exit
# non-zero on any crash, panic, hang (10 s for one input) or out-of-memory
# (2 GB). CI: `fuzz/run.sh 20`; a campaign: `fuzz/run.sh 3600`; only some
# targets: `fuzz/run.sh 3600 ubx_path rinex_path`.
#
# The targets are cargo-fuzz's (`cargo +nightly fuzz run TARGET` works too);
# this script builds them the way cargo-fuzz does (libFuzzer, SanitizerCoverage,
# no sanitizer: the code has no unsafe; overflow checks and debug assertions
# on), so that CI needs nothing beyond the nightly toolchain.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_PER_TARGET=${1:-30}
TOOLCHAIN=${FUZZ_TOOLCHAIN:-+nightly}
TRIPLE=$(rustc $TOOLCHAIN -vV | sed -n 's/^host: //p')
./seed.sh
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares -Cllvm-args=-sanitizer-coverage-stack-depth \
--cfg fuzzing -Cdebug-assertions -Coverflow-checks"
cargo $TOOLCHAIN build --release --bins --target "$TRIPLE" --target-dir target
BIN=target/$TRIPLE/release
status=0
targets=${*:2}
targets=${targets:-$(sed -n 's/^name = "\([a-z_]*\)"$/\1/p' Cargo.toml | grep -v coastnav-fuzz)}
for t in $targets; do
    max_len=4096
    case $t in ubx_path|rinex_path) max_len=32768 ;; rinex_obs|rinex_nav) max_len=16384 ;; esac
    mkdir -p "artifacts/$t"
    echo "== fuzz $t for ${SECONDS_PER_TARGET}s"
    if ! "$BIN/$t" "corpus/$t" -artifact_prefix="artifacts/$t/" -max_total_time="$SECONDS_PER_TARGET" \
        -timeout=10 -rss_limit_mb=2048 -max_len=$max_len -print_final_stats=1 2> "logs-$t.txt"; then
        echo "FAILED: fuzz target $t (input in fuzz/artifacts/$t/, log fuzz/logs-$t.txt)"
        grep -E "ERROR|panicked|SUMMARY|Test unit written" "logs-$t.txt" | head -10
        status=1
    else
        grep -E "stat::number_of_executed_units|DONE" "logs-$t.txt" | tail -2 || true
    fi
done
exit $status
