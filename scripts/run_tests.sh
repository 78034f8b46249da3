#!/usr/bin/env bash
# Lint, then the test suite. Called by `./rig test` with the workspace sourced.
# Default: fast suite (slow studies skipped). RIG_TEST_SLOW=1 (set by CI) also runs
# the studies marked slow, in a second stage; RIG_TEST_SOAK=1 (set by CI) the memory
# soak marked soak, in a third. Extra arguments go to pytest.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

echo "[test] ruff check + format check"
ruff check . || exit 1
ruff format --check . || { echo "[test] run 'ruff format .' to fix formatting"; exit 1; }
echo "[test] layer contract (lint-imports, .importlinter)"
PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" lint-imports --no-cache || exit 1

# Every DDS participant the tests start stays on loopback; test/conftest.py also
# gives each test process its own ROS_DOMAIN_ID.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export MPLBACKEND=Agg

run_pytest() {
  python -m pytest "$@"
  rc=$?
  # pytest exit 5 = no tests collected: treat as failure only if it was not asked for.
  if [[ $rc -eq 5 ]]; then echo "[test] pytest collected no tests"; fi
  return $rc
}

echo "[test] pytest (fast suite)"
run_pytest -q "$@" || exit $?
if [[ "${RIG_TEST_SLOW:-0}" == "1" ]]; then
  echo "[test] pytest (slow studies)"
  run_pytest -q -m slow --run-slow "$@"
  rc=$?
  [[ $rc -eq 5 ]] && rc=0   # no slow tests yet is fine
  [[ $rc -eq 0 ]] || exit $rc
fi
if [[ "${RIG_TEST_SOAK:-0}" == "1" ]]; then
  # the real-time memory soak (test/integration/test_soak.py): RIG_SOAK_MINUTES simulated minutes
  # (default 30); -rP prints its RSS table, RIG_SOAK_CSV keeps the curve
  echo "[test] pytest (soak, ${RIG_SOAK_MINUTES:-30} min in real time)"
  run_pytest -q -rP -m soak --run-soak "$@" || exit $?
fi
