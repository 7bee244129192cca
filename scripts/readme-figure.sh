#!/bin/sh
# Regenerates the README's figure, docs/img/fig6_scan_20ms.svg: the 20 ms scan of Fig. 6 on
# the built-in rectangular mirror, as `mirror paper` writes it. `tests/cli.rs`
# (paper_writes_figures_and_table) fails when the copy is stale.
set -eu
cd "$(dirname "$0")/.."
cargo build --release --quiet
out=target/readme-figure
target/release/mirror paper --out "$out" > /dev/null
mkdir -p docs/img
cp "$out/fig6_scan_20ms.svg" docs/img/fig6_scan_20ms.svg
echo "wrote docs/img/fig6_scan_20ms.svg"
