#!/usr/bin/env bash
# The RTDE decoders under libFuzzer (cargo-fuzz, fuzz/) for a bounded time: CI's coverage-guided
# run beside the stable seeded sweep (rtde/tests/decode_fuzz.rs). Needs the nightly toolchain
# (cargo-fuzz passes -Z sanitizer flags); cargo-fuzz itself is installed into the cache on
# first use. A crash fails the check and leaves its input under fuzz/artifacts/decode/.
#   FUZZ_SECONDS  how long libFuzzer runs (default 60)
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${FUZZ_SECONDS:-60}"
cache="$HOME/.cache/palletwin"
tools="$cache/tools"
export PATH="$tools/bin:$PATH"

if ! cargo +nightly --version >/dev/null 2>&1; then
    # Only the toolchain is missing, not a finding: say so loudly; the stable sweep still ran.
    echo "fuzz_check: SKIPPED: no nightly toolchain on this machine (rustup toolchain list); libFuzzer not run"
    exit 0
fi
if ! cargo-fuzz --version 2>/dev/null | grep -q "0.13.2"; then
    echo "fuzz_check: installing cargo-fuzz 0.13.2 into $tools (about 2 min)"
    cargo install cargo-fuzz --version 0.13.2 --locked --root "$tools" --quiet
fi

# New inputs go to a scratch corpus; the committed seeds are read only.
corpus=$(mktemp -d)
log=$(mktemp)
trap 'rm -rf "$corpus" "$log"' EXIT
if ! cargo +nightly fuzz run decode --target-dir "$cache/fuzz-target" "$corpus" fuzz/seeds \
    -- -max_total_time="$seconds" -print_final_stats=1 >"$log" 2>&1; then
    tail -40 "$log"
    echo "fuzz_check: FAILED: libFuzzer found a failing input (fuzz/artifacts/decode/)"
    exit 1
fi
runs=$(grep -o 'Done [0-9]* runs' "$log" | tail -1 || true)
echo "fuzz_check: OK: ${runs:-runs not reported} in ${seconds} s, no failing input; corpus grew to $(ls "$corpus" | wc -l) inputs"
