#!/bin/sh
# The device zoo's large set: 60 generated devices (10 per family) through `check` and, for
# those it passes, the paper's law on the nominal plant (tests/zoo_property.rs). Prints how
# many held every constraint and why check refused the others.
set -eu
cd "$(dirname "$0")/.."
exec cargo test --release --test zoo_property -- --ignored --nocapture sixty_devices
