#!/usr/bin/env bash
# Copy what a later session needs to resume a run folder (default runs/pair_rule_fp32 into run_fp32/), and what the README's figures are read
# from, into this folder (small files; trees and rows gzipped). Restore with restore.sh.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
run="${1:-$here/../../runs/pair_rule_fp32}"
dst="${2:-$here/run_fp32}"
mkdir -p "$dst"
cp "$run/config.yaml" "$run/settings.json" "$dst/"
for it in "$run"/iter_*; do
  name="$(basename "$it")"
  mkdir -p "$dst/$name"
  for f in "$it"/*.json "$it"/*.jsonl; do
    [ -e "$f" ] || continue
    case "$f" in *.jsonl) gzip -c "$f" > "$dst/$name/$(basename "$f").gz" ;; *) cp "$f" "$dst/$name/" ;; esac
  done
  for a in adapter adapter_sft; do
    if [ -d "$it/$a" ]; then mkdir -p "$dst/$name/$a"; cp "$it/$a"/adapter_config.json "$it/$a"/adapter_model.safetensors "$it/$a"/training_log.json "$dst/$name/$a/"; fi
  done
  if [ -d "$it/eval" ]; then
    mkdir -p "$dst/$name/eval"
    cp "$it/eval"/eval.json "$it/eval"/eval.md "$dst/$name/eval/" 2>/dev/null || true
    if [ -d "$it/eval/episodes" ]; then
      mkdir -p "$dst/$name/eval/episodes"
      for e in "$it/eval/episodes"/*.json; do gzip -c "$e" > "$dst/$name/eval/episodes/$(basename "$e").gz"; done
    fi
  fi
  if [ -d "$it/search/trees" ]; then
    mkdir -p "$dst/$name/search/trees"
    for t in "$it/search/trees"/*.json; do gzip -c "$t" > "$dst/$name/search/trees/$(basename "$t").gz"; done
    for f in "$it/search"/*.json "$it/search"/*.jsonl; do
      [ -e "$f" ] || continue
      case "$f" in *.jsonl) gzip -c "$f" > "$dst/$name/search/$(basename "$f").gz" ;; *) cp "$f" "$dst/$name/search/" ;; esac
    done
  fi
done
du -sh "$dst"
