#!/usr/bin/env bash
# Unpack run/ into runs/pair_rule so that `mctsep run --resume runs/pair_rule` continues it.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
dst="${1:-$here/../../runs/pair_rule}"
mkdir -p "$dst"
cp -r "$here/run/." "$dst/"
find "$dst" -name '*.gz' | while read -r f; do gunzip -f "$f"; done
echo "restored into $dst: mctsep run --resume $dst"
