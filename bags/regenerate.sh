#!/usr/bin/env bash
# Regenerate the shipped bags: one rosbag2 (MCAP, metadata v9) per shipped manoeuvre, recorded
# from the ROS 2 node graph in sim-time lockstep (deterministic: the same code gives the same
# messages), 5 engagements each as the paper's section 5:
#     bash bags/regenerate.sh            (needs the .venv of scripts/main.sh or scripts/test.sh)
# Analyse one with:  .venv/bin/clutch analyze bags/launch1 --plots /tmp/launch1_figures
set -eu
cd "$(dirname "$0")/.."
export HOME="${HOME:-$PWD}" ROS_LOG_DIR="${ROS_LOG_DIR:-$PWD/.ros_log}"
for s in launch1 launch2 launch_upshift; do
  rm -rf "bags/$s"
  .venv/bin/python -m clutch_cli.main run "$s" -n 5 --bag "bags/$s" --no-progress
done
.venv/bin/python -m clutch_cli.main analyze bags/launch1 bags/launch2 bags/launch_upshift --summary bags/summary.md > /dev/null
cat bags/summary.md
