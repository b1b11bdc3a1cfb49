#!/usr/bin/env bash
# Create/update .venv at the repo root, install the project into it, run the main job.
set -eu
cd "$(dirname "$0")/.."
export HOME="${HOME:-$PWD}" ROS_LOG_DIR="${ROS_LOG_DIR:-$PWD/.ros_log}"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --force-reinstall .
for s in launch1 launch2 launch_upshift; do
  .venv/bin/clutch simulate "$s" --out "results/$s"
done
