#!/usr/bin/env bash
# Runs the lint (scripts/lint.sh) and every suite, and exits non-zero if
# any failed: the pytest suites (no roscore needed), then the catkin gtests
# and rostests. `catkin_make run_tests` exits 0 even when tests fail, so the
# verdict comes from catkin_test_results over the result files.
set -o pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
source env.sh
status=0

echo "== lint (ruff, mypy, clang-format)"
bash scripts/lint.sh || status=1

echo "== pytest (tests/python)"
.venv/bin/python -m pytest -q tests/python || status=1

echo "== catkin gtests and rostests"
rm -rf catkin_ws/build/test_results
(cd catkin_ws && catkin_make run_tests -DPYTHON_EXECUTABLE="$top/.venv/bin/python" -j2 >"$top/.venv/run_tests.log" 2>&1) || {
  tail -n 80 .venv/run_tests.log; echo "catkin_make run_tests failed to build or run (log: .venv/run_tests.log)"; status=1; }
if [ -d catkin_ws/build/test_results ]; then
  catkin_test_results --verbose catkin_ws/build/test_results || status=1
else
  echo "no catkin test results were produced"; status=1
fi

[ $status -eq 0 ] && echo "ALL TESTS PASSED" || echo "SOME TESTS FAILED"
exit $status
