#!/usr/bin/env bash
# Create/update .venv at the repo root, install the project into it, run the main job:
# the three manoeuvres of the paper (launch1, launch2, launch_upshift; 5 engagements each)
#   1. batch, in-process (`clutch simulate`, mMPC + FE)          -> results/<s>/ (csv, figures)
#   2. through the ROS 2 node graph (`clutch run`: plant_node, tcu_node, thermal_node as
#      separate processes over DDS, sim-time lockstep), one rosbag2 each  -> results/<s>/bag/
#   3. bag playback analysis (`clutch analyze`, reads only the bags)       -> results/<s>/graph/ (figures)
#      and the summary table (per engagement: slip time, energy, interface peak truth vs observer)
#                                                                          -> results/summary.md
#   4. a small design of experiments on Dask (`clutch sweep config/sweeps/demo.yaml`: mass x grade x
#      ambient, 8 cases)                          -> results/sweeps/demo/ (sweep.parquet, summary.md, maps)
set -eu
cd "$(dirname "$0")/.."
export HOME="${HOME:-$PWD}" ROS_LOG_DIR="${ROS_LOG_DIR:-$PWD/.ros_log}"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --force-reinstall .
N="${ENGAGEMENTS:-5}"
bags=()
for s in launch1 launch2 launch_upshift; do
  .venv/bin/clutch simulate "$s" -n "$N" --controller mmpc --out "results/$s"
  rm -rf "results/$s/bag"            # a bag directory is never overwritten: this job owns this one
  .venv/bin/clutch run "$s" -n "$N" --bag "results/$s/bag"
  bags+=("results/$s/bag")
done
.venv/bin/clutch analyze "${bags[@]}" --plots results/graph --summary results/summary.md
.venv/bin/clutch sweep config/sweeps/demo.yaml --out results/sweeps/demo
echo "wrote results/<scenario>/ (simulate), results/<scenario>/bag (graph), results/graph/<scenario>/ (figures from the bags), results/summary.md, results/sweeps/demo/ (sweep map)"
