#!/usr/bin/env bash
# Cross-check the Rust protocol codec against python cantools.
# Creates (or reuses) a venv with cantools under ${HPS_CACHE:-$HOME/.cache/hps},
# builds the `frames` example and runs tests/cantools_crosscheck.py from the
# repository root. Works from any directory.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

cache="${HPS_CACHE:-$HOME/.cache/hps}"
venv="$cache/venv"
if ! "$venv/bin/python" -c 'import cantools' 2>/dev/null; then
    mkdir -p "$cache"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check cantools
fi

cargo build --quiet --release --example frames
target_dir="$(cargo metadata --format-version 1 --no-deps | "$venv/bin/python" -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')"
FRAMES_BIN="$target_dir/release/examples/frames" exec "$venv/bin/python" tests/cantools_crosscheck.py
