#!/usr/bin/env bash
# `make lint`: ruff (pyflakes, pycodestyle, bugbear, pyupgrade, import order) on
# every Python file, mypy on the two Python packages, clang-format on the C++.
# Settings: pyproject.toml ([tool.ruff], [tool.mypy]) and .clang-format.
# Exits non-zero on any finding; `scripts/lint.sh --fix` applies ruff's safe
# fixes and clang-format in place first.
set -o pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
status=0
fix=0
[ "${1:-}" = --fix ] && fix=1

cpp=$(find catkin_ws/src -name '*.cpp' -o -name '*.hpp' | sort)

if [ $fix -eq 1 ]; then
  .venv/bin/ruff check --fix . || true
  clang-format -i $cpp
fi

echo "== ruff"
.venv/bin/ruff check . || status=1
echo "== mypy"
.venv/bin/mypy || status=1
echo "== clang-format"
clang-format --dry-run --Werror $cpp || status=1

[ $status -eq 0 ] && echo "LINT PASSED" || echo "LINT FAILED"
exit $status
