#!/usr/bin/env bash
# Unpack an archived run (default run_fp32/) into runs/ so that `mctsep run --resume` continues it:
#   restore.sh [ARCHIVE [DST]]   e.g. restore.sh run runs/pair_rule for the first, bf16 attempt
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
src="${1:-$here/run_fp32}"
dst="${2:-$here/../../runs/pair_rule_fp32}"
mkdir -p "$dst"
cp -r "$src/." "$dst/"
find "$dst" -name '*.gz' | while read -r f; do gunzip -f "$f"; done
echo "restored into $dst: mctsep run --resume $dst"
