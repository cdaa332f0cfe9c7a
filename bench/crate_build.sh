#!/usr/bin/env bash
# Build times of a crate written by `tgxc build` (issue 17 item 3), each
# from an empty target directory of its own:
#   1. the library alone (`--lib --no-default-features`: the generated
#      module over tgx-problem, no solver), cold;
#   2. the solver binary (default features: tgx-runtime with faer,
#      clarabel, plotters), cold, `--release` as its main.rs says to run it;
#   3. the binary again after the model is edited and the crate rewritten
#      (`tgxc build --force`), warm, `--release`.
# Usage: [TGXC=...] bench/crate_build.sh [MODEL.tgx]   (default examples/fast_tsp_dwell.tgx)
# Prints one line per build; run on an idle machine (`nproc` cores).
set -euo pipefail
cd "$(dirname "$0")/.."
model=${1:-examples/fast_tsp_dwell.tgx}
work=$(mktemp -d /tmp/tgx-crate-build.XXXXXX)
trap 'rm -rf "$work"' EXIT
# TGXC=path/to/tgxc skips building the release CLI.
if [ -z "${TGXC:-}" ]; then cargo build --release -q -p tgxc; fi
tgxc=${TGXC:-target/release/tgxc}
"$tgxc" build "$model" -o "$work/crate" >/dev/null
secs() { local t0=$(date +%s.%N); "$@" >/dev/null 2>&1; echo "$(date +%s.%N) - $t0" | bc; }
cd "$work/crate"
lib=$(CARGO_TARGET_DIR="$work/t-lib" secs cargo build --offline --lib --no-default-features)
libr=$(CARGO_TARGET_DIR="$work/t-lib" secs cargo build --offline --release --lib --no-default-features)
bin=$(CARGO_TARGET_DIR="$work/t-bin" secs cargo build --offline --release)
cd - >/dev/null
# Edit the model (a comment line is enough to change the text; a real edit
# regenerates the module the same way) and rewrite the crate.
cp "$model" "$work/edited.tgx"
printf '\n// edited\n' >> "$work/edited.tgx"
"$tgxc" build "$work/edited.tgx" -o "$work/crate" --force >/dev/null
cd "$work/crate"
touch src/lib.rs
warm=$(CARGO_TARGET_DIR="$work/t-bin" secs cargo build --offline --release)
echo "model $model on $(nproc) cores"
printf 'library, cold (no solver)   %6.1f s dev, %6.1f s release\n' "$lib" "$libr"
printf 'binary, cold                %6.1f s\n' "$bin"
printf 'binary, warm after an edit  %6.1f s\n' "$warm"
