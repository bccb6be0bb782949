#!/usr/bin/env bash
# Runs every cargo-fuzz target for a bounded time (default 60 s each) and copies any crash
# input into rust/fuzz/regressions/<target>/, which `cargo test` replays
# (rust/crashmc-core/tests/fuzz_regressions.rs). Not part of CI's critical path.
#
#   bash rust/fuzz/run.sh [seconds-per-target] [target ...]
#
# Needs the nightly toolchain and cargo-fuzz (cargo install cargo-fuzz).
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-60}"; shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || mapfile -t targets < <(cargo +nightly fuzz list --fuzz-dir .)
status=0
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t" "regressions/$t"
    echo "== $t: ${secs}s"
    if ! cargo +nightly fuzz run --fuzz-dir . "$t" "corpus/$t" -- -max_total_time="$secs" -max_len=512 \
            -artifact_prefix="artifacts/$t/" 2>&1 | tail -n 4; then
        status=1
    fi
    for f in artifacts/"$t"/crash-* artifacts/"$t"/timeout-* artifacts/"$t"/oom-*; do
        [ -e "$f" ] || continue
        cp "$f" "regressions/$t/"
        echo "!! $t: kept $(basename "$f") as a regression input"
        status=1
    done
done
exit $status
