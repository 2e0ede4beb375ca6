#!/usr/bin/env bash
# Runs every benchmark script (scripts/bench_*) in turn; each prints its figures.
set -eo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
source env.sh
for b in scripts/bench_*; do
  [ "$b" = scripts/bench_all.sh ] && continue
  echo "== $b"
  case "$b" in
    *.py) .venv/bin/python "$b" ;;
    *.sh) bash "$b" ;;
  esac
  echo
done
