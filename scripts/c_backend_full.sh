#!/bin/sh
# The C back end on 10⁴ random states per function (tests/c_backend.rs, --ignored): every
# built-in under every law, the double C against mirror's evaluator, bit for bit.
set -eu
cd "$(dirname "$0")/.."
exec cargo test --release --test c_backend -- --ignored --nocapture ten_thousand
