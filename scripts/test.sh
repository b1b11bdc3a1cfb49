#!/usr/bin/env bash
# Create/update .venv at the repo root, install the project into it, run the whole suite.
# Used verbatim by the README and by .ci/run.  Two passes: the tests without real node
# processes on every core (pytest-xdist), then the `ros` tests (real processes over DDS, each
# graph pinned to the machine's CPUs, timing-sensitive) alone.  pytest's "no tests collected"
# (5) of a pass is not a failure (a -k/-m selection may leave one pass empty).
set -u
cd "$(dirname "$0")/.."
export HOME="${HOME:-$PWD}" ROS_LOG_DIR="${ROS_LOG_DIR:-$PWD/.ros_log}"
[ -x .venv/bin/python ] || python3 -m venv .venv || exit 1
.venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt || exit 1
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --force-reinstall . || exit 1
workers=$(.venv/bin/python -c "import os; print(max(1, len(os.sched_getaffinity(0))))")
rc=0
# CLUTCH_LONG_TESTS=1 adds a third pass: the `long` diagnosis checks (interval coverage over 20
# generated cases, mechanism families, logs of the independent simulator, the hidden
# cushion-softening and touch-point cases, two hidden effects at once, the example log through
# the fleet layer), minutes each
passes=("not ros and not long" "ros")
[ "${CLUTCH_LONG_TESTS:-0}" = "1" ] && passes+=("long and not ros")
for pass in "${passes[@]}"; do
  # worksteal: a worker that runs out of tests takes queued ones from the other (the diagnosis
  # tests take 10-120 s each and would otherwise leave one worker idle at the end)
  if [ "$pass" = "ros" ]; then par=(); else par=(-n "$workers" --dist worksteal); fi
  .venv/bin/python -m pytest -q -p no:cacheprovider "${par[@]}" -m "$pass" test "$@"
  r=$?
  if [ "$r" -eq 5 ]; then echo "pytest: no test selected in the '$pass' pass"; r=0; fi
  [ "$r" -ne 0 ] && rc=$r
done
exit "$rc"
