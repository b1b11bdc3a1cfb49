"""``clutch run SCENARIO [--engagements N] [--bag DIR] [--realtime]``: the node graph over DDS.

Starts ``thermal_node``, ``tcu_node`` and ``plant_node`` as separate processes, each in
its own process group, on a private ``ROS_DOMAIN_ID`` with localhost-only discovery
(:mod:`clutch_ros.launcher`), records every topic into one rosbag2 (MCAP, metadata
version 9, written by ``rosbags`` from the serialized messages, :mod:`.recorder`), shows
a progress bar of simulated time on stderr, and prints the per-engagement summary read
back from the bag (:mod:`clutch_analysis.bag`).

SIGINT/SIGTERM: the nodes are stopped (SIGINT to each group, then SIGTERM, SIGKILL), the
messages already received are written and the bag is closed - it opens and holds every
message up to the stop; exit code 130 (SIGINT) or 143 (SIGTERM).  An existing bag
directory, an unknown scenario or a node refusing its parameters: one line, exit 2.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import signal
import sys
from pathlib import Path

from clutch_analysis.bag import analyze_bag
from clutch_analysis.report import print_report
from clutch_plant.scenario import load_scenario

__all__ = ["add_parser", "run"]

#: the ROS side of ``clutch run`` (imports rclpy): loaded when the command runs, so that the
#: other sub-commands of ``clutch`` never import rclpy
GRAPH_RUN_MODULE = "clutch_ros.graph_run"
#: ``--composed``: the three nodes and the recorder in one process (imports rclpy too)
COMPOSED_MODULE = "clutch_ros.composed"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "run", help="run a manoeuvre through the ROS 2 node graph and record a bag",
        description="Run SCENARIO through plant_node, tcu_node and thermal_node (separate "
                    "processes over DDS) and record every topic into a rosbag2 (MCAP).")
    p.add_argument("scenario", metavar="SCENARIO",
                   help="shipped name (launch1, launch2, launch_upshift) or path to a scenario YAML")
    p.add_argument("--engagements", "-n", type=int, default=None,
                   help="number of load cycles (default: the scenario's load_cycles, 5 as the paper's section 5)")
    p.add_argument("--bag", default=None,
                   help="bag directory to create (must not exist; default rosbag2_<scenario>_<time>)")
    p.add_argument("--realtime", action="store_true",
                   help="wall-clock 100 Hz HIL mode (default: deterministic sim-time lockstep)")
    p.add_argument("--controller", default=None,
                   help="controller of tcu_node (default: graph.yaml's, clutch_tcu.controllers.DEFAULT_CONTROLLER)")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID to use (default: a free private id in 101..232)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="extra ROS parameter for one node, e.g. tcu_node:graph.drop_command_fraction:=0.1")
    p.add_argument("--ros2-run", action="store_true",
                   help="start the nodes through the installed <prefix>/lib/clutch_tcu executables "
                        "(what `ros2 run clutch_tcu <node>` starts) instead of `python -m`")
    p.add_argument("--composed", action="store_true",
                   help="the three nodes and the recorder in one process, one wait set (clutch_ros.composed); "
                        "default: separate node processes (the HIL set-up)")
    p.add_argument("--rt-priority", type=int, default=0, metavar="P",
                   help="with --realtime: run the nodes under SCHED_FIFO priority P (1-99; root, CAP_SYS_NICE "
                        "or RLIMIT_RTPRIO; refused: they run as without); default 0: normal scheduling")
    p.add_argument("--json", action="store_true", help="print the bag summary as JSON")
    return p


def default_bag(scenario_name: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d_%H%M%S")
    return Path(f"rosbag2_{Path(scenario_name).stem}_{stamp}")


def run(args) -> int:
    graph_run = importlib.import_module(GRAPH_RUN_MODULE)
    extra = graph_run.parse_extra(args.param)
    bag = Path(args.bag) if args.bag else default_bag(args.scenario)
    cycles = load_scenario(args.scenario).load_cycles if args.engagements is None else args.engagements
    runner = importlib.import_module(COMPOSED_MODULE).run_composed if args.composed else graph_run.run_graph
    res = runner(args.scenario, cycles, bag, realtime=args.realtime, controller=args.controller,
                 domain_id=args.domain_id, progress=not args.no_progress, extra_params=extra,
                 wrappers=args.ros2_run, rt_priority=args.rt_priority)
    n = sum(res.get("messages", {}).values())
    if res["signal"] is not None:
        name = signal.Signals(res["signal"]).name
        print(f"clutch run: stopped by {name} at {res['sim_s']:.2f} s simulated; bag {bag} holds {n} messages",
              file=sys.stderr)
        return 128 + int(res["signal"])
    if not res["completed"]:
        bad = {k: v for k, v in res["node_exit"].items() if v not in (0, -2, -15)}
        print(f"clutch run: error: the graph stopped at {res['sim_s']:.2f} s of {res['total_s']:.2f} s "
              f"(node exit codes {bad or res['node_exit']}; logs in {res['log_dir']}); bag {bag} holds {n} messages",
              file=sys.stderr)
        return 1
    print(f"clutch run: {args.scenario} x {cycles}: {res['sim_s']:.2f} s simulated in "
          f"{res['wall_s']:.1f} s wall incl. start-up ({res.get('stepping_rtf', float('nan')):.1f}x real time "
          f"while stepping), "
          f"{n} messages -> {bag}", file=sys.stderr if args.json else sys.stdout)
    print_report(analyze_bag(bag), as_json=args.json)
    return 0
