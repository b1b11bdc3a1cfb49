"""Benchmark of the ROS 2 node graph (issue #5).  Prints figures; asserts nothing.

1. Sim-time lockstep graph, launch1 x 5 (mMPC, FE truth, ROM observer): real-time factor
   of the stepping (start-up excluded; target >= 10x) and including start-up, next to
   ``clutch simulate`` of the same run in this process (same controller and models).
2. Real-time mode (100 Hz wall clock): p99 period jitter, p99 lateness after the deadline
   and missed control deadlines over >= 60 s (launch1 x 8 = 67.6 s).
3. Bag write overhead: the recorder process's CPU per simulated second and per message,
   the bag size, and the rosbags writer alone (re-writing the recorded raw messages).

    .venv/bin/python bench/bench_graph.py [--quick]     # --quick: x1 and 10 s real time
    .venv/bin/python bench/bench_graph.py --lockstep-only --repeats 3 --trace
    .venv/bin/python bench/bench_graph.py --repeats 3 --trace --write-docs   # docs/figures/bench_graph.md

``--repeats N`` alternates N pairs (simulate, graph) and prints each pair's ratio and the
median; ``--trace`` adds the per-step critical path of the last graph run (DDS hops,
controller, FE, publishing; ``CLUTCH_NODE_TRACE``, :mod:`clutch_ros.steptrace`) and the
CPU time per step of each process.

The machine is shared: the figures are of this run; the ratio graph/simulate is the one
to compare between machines.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from clutch_tcu.tcu_params import load_tcu_params
from clutch_sim.factory import make_thermal

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import docs_figures  # noqa: E402  (bench/docs_figures.py)


def _simulate(n: int):
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    from clutch_sim.simulator import simulate
    from clutch_tcu.mmpc import MmpcController

    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    ctrl = MmpcController(sc, pp, load_tcu_params())
    th = make_thermal("full", pp)[0]
    t0 = time.perf_counter()
    res = simulate(sc, pp, ctrl, th, n)
    wall = time.perf_counter() - t0
    return float(res.series["t_s"][-1]), wall


def _timing(bag):
    from clutch_analysis.bag import read_bag
    d = read_bag(bag)
    plant = [t for t in d.timing if t[1] == "plant_node"]
    tcu = [t for t in d.timing if t[1] == "tcu_node"]
    return d, (plant[-1][4] if plant else {}), (tcu[-1][4] if tcu else {})


def _writer_alone(bag, tmp):
    """Re-write the bag's raw messages with the same rosbags Writer settings [us/message]."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    from clutch_analysis.bag import raw_messages

    msgs = list(raw_messages(bag))
    store = get_typestore(Stores.ROS2_JAZZY)
    out = Path(tmp) / "rewrite"
    t0 = time.perf_counter()
    w = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    conns = {}
    for topic, typ, t, raw in msgs:
        c = conns.get(topic)
        if c is None:
            c = conns[topic] = w.add_connection(topic, typ, typestore=store)
        w.write(c, t, raw)
    w.close()
    dt = time.perf_counter() - t0
    return dt / len(msgs) * 1e6, len(msgs)


def _proc_cpu_s(pid: int) -> float:
    """utime + stime of every thread of ``pid`` so far [s] (Linux /proc; NaN elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")


def _graph_once(n: int, tmp: Path, tag: str, trace_dir: Path | None = None):
    """One lockstep run; -> (run_graph result, CPU ms per step of each process while stepping)."""
    from clutch_ros.graph_run import run_graph

    cpu = {}

    def on_progress(sim_s, ctl):
        pids = {name: p.pid for name, p in ctl.procs.items()}
        pids["recorder"] = os.getpid()
        if sim_s > 0 and "a" not in cpu:
            cpu["a"] = (sim_s, {k: _proc_cpu_s(p) for k, p in pids.items()})
        if "a" in cpu and sim_s >= cpu["total"] - 1e-9 and "b" not in cpu:
            cpu["b"] = (sim_s, {k: _proc_cpu_s(p) for k, p in pids.items()})
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    sc = load_scenario("launch1")
    tc = scenario_plant_params(sc).sim.control_period_s
    cpu["total"] = round(sc.cycle_s / tc) * tc * n
    if trace_dir is not None:
        trace_dir.mkdir(parents=True, exist_ok=True)
        os.environ["CLUTCH_NODE_TRACE"] = str(trace_dir)
    try:
        res = run_graph("launch1", n, tmp / f"lockstep_{tag}", progress=False, log_dir=tmp / f"logs_{tag}",
                        on_progress=on_progress)
    finally:
        os.environ.pop("CLUTCH_NODE_TRACE", None)
    per_step = {}
    if "a" in cpu and "b" in cpu:
        steps = (cpu["b"][0] - cpu["a"][0]) / tc
        per_step = {k: (cpu["b"][1][k] - cpu["a"][1][k]) / steps * 1e3 for k in cpu["a"][1]}
    return res, per_step


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="launch1 x1 and ~10 s of real time")
    ap.add_argument("--lockstep-only", action="store_true", help="only part 1 (sim-time graph vs simulate)")
    ap.add_argument("--repeats", type=int, default=1, help="part 1: alternate N (simulate, graph) pairs")
    ap.add_argument("--trace", action="store_true", help="part 1: per-step critical path of the last graph run")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    with docs_figures.recorded("bench_graph", args.write_docs):
        return _bench(args)


def _bench(args) -> int:
    os.environ.setdefault("HOME", tempfile.gettempdir())
    os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.environ["HOME"], ".ros", "log"))
    from clutch_ros.graph_run import run_graph

    n = 1 if args.quick else 5
    n_rt = 1 if args.quick else 8
    tmp = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    try:
        print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
        # 1. sim-time graph vs clutch simulate (alternated pairs)
        ratios = []
        for rep in range(max(1, args.repeats)):
            last = rep == max(1, args.repeats) - 1
            sim_s, sim_wall = _simulate(n)
            res, cpu = _graph_once(n, tmp, str(rep), tmp / "trace" if (args.trace and last) else None)
            if not res["completed"]:
                print("lockstep run did not complete", res["node_exit"])
                return 1
            d, pt, tt = _timing(tmp / f"lockstep_{rep}")
            rtf_step = res["stepping_rtf"]
            rtf_all = res["sim_s"] / res["wall_s"]
            rtf_sim = sim_s / sim_wall
            ratios.append((rtf_step, rtf_sim))
            print(f"\n1. sim-time lockstep graph, launch1 x {n} ({res['sim_s']:.2f} s simulated, mMPC, FE truth, "
                  f"ROM observer), pair {rep + 1}/{max(1, args.repeats)}, load {os.getloadavg()[0]:.2f}")
            print(f"   graph stepping:          {res['stepping_wall_s']:7.2f} s wall  -> {rtf_step:6.1f}x real time (target >= 10x)")
            print(f"   graph incl. start-up:    {res['wall_s']:7.2f} s wall  -> {rtf_all:6.1f}x")
            print(f"   clutch simulate (same):  {sim_wall:7.2f} s wall  -> {rtf_sim:6.1f}x")
            print(f"   ratio graph/simulate (stepping): {rtf_step / rtf_sim:.3f}")
            print(f"   plant step+publish p50/p99: {float(pt.get('step_wall_p50_ms', 'nan')):.2f} / "
                  f"{float(pt.get('step_wall_p99_ms', 'nan')):.2f} ms; wait for TCU p50/p99: "
                  f"{float(pt.get('wait_p50_ms', 'nan')):.2f} / {float(pt.get('wait_p99_ms', 'nan')):.2f} ms; "
                  f"controller step p99 {float(tt.get('controller_step_p99_ms', 'nan')):.2f} ms")
            if cpu:
                print("   CPU per step while stepping [ms]: " + ", ".join(f"{k} {v:.2f}" for k, v in cpu.items())
                      + f"; total {sum(cpu.values()):.2f}")
        if len(ratios) > 1:
            import statistics
            print(f"\n   {len(ratios)} pairs: graph " + " / ".join(f"{g:.1f}x" for g, _ in ratios)
                  + ", simulate " + " / ".join(f"{s:.1f}x" for _, s in ratios)
                  + f"; median ratio graph/simulate {statistics.median(g / s for g, s in ratios):.3f}")
        if args.trace:
            from clutch_ros.steptrace import critical_path
            print("\n   per-step critical path of the last graph run (us; CPU = thread CPU time):")
            for label, p50, mean, p90 in critical_path(tmp / "trace"):
                print(f"   {label:55s} p50 {p50:7.1f}  mean {mean:7.1f}  p90 {p90:7.1f}")
        if args.lockstep_only:
            print(f"\nload average at end: {os.getloadavg()[0]:.2f}")
            return 0
        # 3. bag overhead (from the last lockstep run)
        msgs = sum(res["messages"].values())
        us_msg, n_msgs = _writer_alone(tmp / f"lockstep_{max(1, args.repeats) - 1}", tmp)
        print(f"\n3. bag write overhead ({msgs} messages, {res['bag_bytes'] / 1e6:.2f} MB, "
              f"{res['bag_bytes'] / res['sim_s'] / 1e3:.0f} kB per simulated s)")
        print(f"   recorder process CPU: {res['recorder_cpu_s']:.2f} s = {res['recorder_cpu_s'] / res['sim_s'] * 1e3:.1f} ms "
              f"per simulated s (incl. its start-up: imports, rclpy, discovery)")
        print(f"   recorder CPU while stepping: {res.get('recorder_cpu_per_msg_s', float('nan')) * 1e6:.1f} us per message "
              f"(take from DDS + write)")
        print(f"   rosbags writer alone: {us_msg:.1f} us per message ({n_msgs} messages re-written)")
        # 2. real time
        res_rt = run_graph("launch1", n_rt, tmp / "realtime", realtime=True, progress=False, log_dir=tmp / "logs_rt")
        d, pt, _ = _timing(tmp / "realtime")
        md = int(d.series["missed_deadlines"][-1]) if d.series["t_s"].size else -1
        steps = d.series["t_s"].size
        print(f"\n2. real-time mode, 100 Hz, launch1 x {n_rt} ({res_rt['sim_s']:.1f} s wall-clock manoeuvre, "
              f"completed={res_rt['completed']})")
        print(f"   period jitter p99: {float(pt.get('period_jitter_p99_ms', 'nan')):.2f} ms; lateness p99: "
              f"{float(pt.get('lateness_p99_ms', 'nan')):.2f} ms (over {pt.get('steps_in_figures', '?')} ticks)")
        print(f"   missed control deadlines: {md} of {steps} ({md / max(steps, 1) * 100:.2f} %)")
        print(f"\nload average at end: {os.getloadavg()[0]:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
