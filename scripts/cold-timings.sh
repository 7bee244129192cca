#!/usr/bin/env bash
# Cold-build timings: `cargo build --release` and `cargo test --workspace` from an empty
# target directory, each with cargo's --timings report (an HTML file per build, listing
# every crate's compile time), then the test run (each line stamped with the seconds since
# the script began) and `cargo package --workspace` as .ci/run runs them.
#
#   scripts/cold-timings.sh [SOURCE_DIR] [TARGET_DIR]
#
# SOURCE_DIR defaults to this checkout, TARGET_DIR to SOURCE_DIR/target/cold (under target/,
# which git and the tests ignore; removed first, and again at the end unless KEEP_TARGET=1).
# The reports (cargo's --timings HTML, the logs, summary.txt) go to TARGET_DIR-reports/.
# STEPS picks steps (default "release compile run package"; run and package need compile). Honours CARGO_BUILD_JOBS (e.g. CARGO_BUILD_JOBS=2 for a 2-core CI).
# Prints one line per step, `step: N s`, wall-clock time; on a shared machine these are
# upper bounds.
set -euo pipefail
src="$(cd "${1:-$(dirname "$0")/..}" && pwd)"
target="${2:-$src/target/cold}"
reports="$target-reports"
rm -rf "$target" "$reports"
mkdir -p "$reports"
export CARGO_TARGET_DIR="$target" CARGO_TERM_COLOR=never
cd "$src"
cargo fetch --quiet
step() {
    local name="$1"
    shift
    local t0 t1
    t0=$(date +%s)
    "$@" >"$reports/$name.log" 2>&1 || {
        echo "$name: FAILED (see $reports/$name.log)"
        return 1
    }
    t1=$(date +%s)
    echo "$name: $((t1 - t0)) s" | tee -a "$reports/summary.txt"
}
echo "jobs: ${CARGO_BUILD_JOBS:-all cores} ($(nproc) cores), $(date -u +%FT%TZ), $(git rev-parse --short HEAD 2>/dev/null || echo no-git)" \
    | tee "$reports/summary.txt"
steps=" ${STEPS:-release compile run package} "
if [[ $steps == *" release "* ]]; then
    step "cargo build --release (cold)" cargo build --release --timings
    cp "$target"/cargo-timings/cargo-timing.html "$reports/release.html"
    rm -rf "$target"
fi
[[ $steps == *" compile "* ]] || { rm -rf "$target"; exit 0; }
step "cargo test --workspace --no-run (cold compile)" cargo test --workspace --no-run --timings
cp "$target"/cargo-timings/cargo-timing.html "$reports/test-compile.html"
# Each output line prefixed with the seconds since the run began: the gap between one
# `Running` line and the next is that test binary's time (macro_ui's includes trybuild's build).
stamped() { "$@" 2>&1 | while IFS= read -r l; do printf '%5d %s\n' "$SECONDS" "$l"; done; return "${PIPESTATUS[0]}"; }
[[ $steps == *" run "* ]] && step "cargo test --workspace (run, after the compile)" stamped cargo test --workspace
grep -E "Running|Doc-tests|test result" "$reports/cargo test --workspace (run, after the compile).log" \
    >"$reports/test-runs.txt" || true
# As .ci/run does it, after the tests in the same target directory.
[[ $steps == *" package "* ]] && step "cargo package --workspace (verify, after the tests)" \
    cargo package --workspace --exclude firmware-build --exclude mirror-no-std
if [ "${KEEP_TARGET:-0}" != 1 ]; then rm -rf "$target"; fi
echo "reports: $reports"
