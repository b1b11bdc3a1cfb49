"""Benchmark of the ROS 2 node graph (issues #5, #15).  Prints figures; asserts nothing.

1. Sim-time lockstep graph, launch1 x 5 (mMPC, FE truth, ROM observer): real-time factor
   of the stepping (start-up excluded; targets >= 12x as separate processes, >= 20x composed)
   and including start-up, for the separate-process graph (``clutch run``) and the composed
   graph (``clutch run --composed``: one process, one wait set, :mod:`clutch_ros.composed`),
   next to ``clutch simulate`` of the same run in this process (same controller and models),
   each triple run back to back; with the CPU per step of each process (separate) and of
   each node's callbacks, the plant's step and the loop (composed).
2. Real-time mode (100 Hz wall clock), separate and composed: missed control deadlines,
   lateness of the plant's tick after its absolute deadline p50 / p99 / max, p99 period
   jitter, over >= 60 s (launch1 x 8 = 67.6 s; ``--realtime-deadlines S``: >= S s), with
   ``--load`` one CPU-bound job on the machine during the runs (``python -c 'while True:
   pass'``, one core's worth); ``--rt-priority P``: the composed process under SCHED_FIFO P.
3. Bag write overhead: the recorder process's CPU per simulated second and per message,
   the bag size, and the rosbags writer alone (re-writing the recorded raw messages).
4. Executor cost (``--executor``): one same-process DDS delivery (publish, wait, take) with
   a bare rcl wait set (the nodes' and the composed graph's loop) against rclpy's
   ``SingleThreadedExecutor.spin_once`` on the same subscription.

    .venv/bin/python bench/bench_graph.py [--quick]     # --quick: x1 and 10 s real time
    .venv/bin/python bench/bench_graph.py --lockstep-only --repeats 3 --trace
    .venv/bin/python bench/bench_graph.py --realtime-deadlines 60 --load
    .venv/bin/python bench/bench_graph.py --repeats 3 --trace --executor --load --write-docs   # docs/figures/bench_graph.md

``--repeats N`` alternates N triples (simulate, graph, composed graph) and prints each one's
ratios and the medians; ``--trace`` adds the per-step critical path of the last separate-process
graph run (DDS hops, controller, FE, publishing; ``CLUTCH_NODE_TRACE``,
:mod:`clutch_ros.steptrace`).

The machine is shared: the figures are of this run; the ratio graph/simulate is the one
to compare between machines.
"""

from __future__ import annotations

import argparse
import ast
import math
import os
import shutil
import statistics
import subprocess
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


def _composed_once(n: int, tmp: Path, tag: str, *, realtime: bool = False, rt_priority: int = 0):
    """One composed run (``clutch run --composed``); its result carries the CPU per step."""
    from clutch_ros.composed import run_composed

    return run_composed("launch1", n, tmp / f"composed_{tag}", realtime=realtime, progress=False,
                        log_dir=tmp / f"logs_c{tag}", rt_priority=rt_priority)


#: the executor comparison, run in a child process (its own rclpy context and domain)
_EXECUTOR_CODE = r"""
import sys, time
import rclpy, rclpy.serialization
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from clutch_ros.msgs import publisher_qos, subscriber_qos
from clutch_ros.rclpy_private import take_message, wait_set
N = int(sys.argv[1])
rclpy.init()
a, b = rclpy.create_node("bench_writer"), rclpy.create_node("bench_reader")
pub = a.create_publisher(JointState, "bench", publisher_qos(1000))
got = []
sub = b.create_subscription(JointState, "bench", got.append, subscriber_qos(1000), raw=True)
data = bytes(rclpy.serialization.serialize_message(JointState(name=["engine", "clutch_disc", "actuator"],
                                                              position=[0.0] * 3, velocity=[0.0] * 3, effort=[0.0] * 3)))
time.sleep(0.5)
def run(step):
    for _ in range(200):
        step()
    t0, w0 = time.thread_time_ns(), time.perf_counter_ns()
    for _ in range(N):
        step()
    return (time.thread_time_ns() - t0) / N / 1e3, (time.perf_counter_ns() - w0) / N / 1e3
def publish_only():
    pub.publish(data)
    take_message(sub)
ws = wait_set(a.context, 1, 0, 0)
def waitset():
    pub.publish(data)
    ws.clear_entities(); ws.add_subscription(sub.handle); ws.wait(1_000_000_000)
    if not ws.get_ready_entities("subscription") or take_message(sub) is None:
        raise SystemExit("wait set: no message")
ex = SingleThreadedExecutor(); ex.add_node(a); ex.add_node(b)
def executor():
    pub.publish(data)
    ex.spin_once(timeout_sec=1.0)
r = {"publish+take": run(publish_only), "wait set": run(waitset)}
n0 = len(got); r["executor"] = run(executor)
assert len(got) - n0 == N + 200
print(repr(r))
"""


def _executor_bench(n: int = 2000) -> None:
    from clutch_ros.launcher import allocate_domain, node_env

    with allocate_domain() as lease:
        r = subprocess.run([sys.executable, "-c", _EXECUTOR_CODE, str(n)], capture_output=True, text=True,
                           env=node_env(lease.domain_id), timeout=300)
    if r.returncode != 0:
        print("   executor bench failed:", r.stderr.strip().splitlines()[-1:])
        return
    got = ast.literal_eval(r.stdout.strip().splitlines()[-1])
    print(f"\n4. one same-process DDS delivery (JointState, raw CDR, reliable), {n} messages, load {os.getloadavg()[0]:.2f}"
          " (CPU / wall per message, us)")
    for k, label in (("publish+take", "publish + take (no wait)"), ("wait set", "publish + rcl wait set + take"),
                     ("executor", "publish + SingleThreadedExecutor.spin_once")):
        print(f"   {label:45s} {got[k][0]:7.1f} / {got[k][1]:7.1f}")
    print(f"   executor / wait set (CPU): {got['executor'][0] / got['wait set'][0]:.1f}x")


class _CpuHog:
    """One CPU-bound job on the machine while the context runs (``python -c 'while True: pass'``)."""

    CMD = [sys.executable, "-c", "while True: pass"]

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.proc = None

    def __enter__(self):
        if self.enabled:
            self.proc = subprocess.Popen(self.CMD, stdin=subprocess.DEVNULL)
            time.sleep(1.0)
        return self

    def __exit__(self, *exc):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()


def _realtime_run(mode: str, n_rt: int, tmp: Path, load: bool, rt_priority: int) -> None:
    from clutch_ros.graph_run import run_graph

    bag = tmp / f"realtime_{mode}"
    with _CpuHog(load):
        l0 = os.getloadavg()[0]
        if mode == "composed":
            res = _composed_once(n_rt, tmp, "rt", realtime=True, rt_priority=rt_priority)
            bag = Path(res["bag"])
        else:
            res = run_graph("launch1", n_rt, bag, realtime=True, progress=False, log_dir=tmp / "logs_rt",
                            rt_priority=rt_priority)
        l1 = os.getloadavg()[0]
    d, pt, _ = _timing(bag)
    md = int(d.series["missed_deadlines"][-1]) if d.series["t_s"].size else -1
    steps = d.series["t_s"].size
    job = "with one CPU-bound job (python -c 'while True: pass')" if load else "no extra job"
    if mode == "composed":
        prio = f", {res.get('priority', 'SCHED_OTHER')}"
    else:
        sch = res.get("scheduling") or {}
        prio = ", " + (", ".join(f"{k} {v}" for k, v in sch.items()) if sch else "SCHED_OTHER")
    print(f"\n2. real-time mode, 100 Hz, {mode} graph{prio}, launch1 x {n_rt} ({res['sim_s']:.1f} s wall-clock "
          f"manoeuvre, completed={res['completed']}), {job}; load {l0:.2f} at start, {l1:.2f} at end")
    print(f"   missed control deadlines: {md} of {steps} ({md / max(steps, 1) * 100:.2f} %)")
    print(f"   lateness of the tick after its deadline p50 / p99 / max: {float(pt.get('lateness_p50_ms', 'nan')):.3f} / "
          f"{float(pt.get('lateness_p99_ms', 'nan')):.3f} / {float(pt.get('lateness_max_ms', 'nan')):.3f} ms; "
          f"period jitter p99 {float(pt.get('period_jitter_p99_ms', 'nan')):.3f} ms "
          f"(over {pt.get('steps_in_figures', '?')} ticks); ticks later than a period: "
          f"{pt.get('ticks_late_over_period', '?')}")
    if mode == "composed" and res.get("lateness_ms"):
        print(f"   (composed: the latest tick was tick {res['lateness_ms']['max_at_tick']}; ticks later than a period at "
              f"{res['lateness_ms']['late_over_period_at'] or 'none'})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="launch1 x1 and ~10 s of real time")
    ap.add_argument("--lockstep-only", action="store_true", help="only part 1 (sim-time graphs vs simulate)")
    ap.add_argument("--repeats", type=int, default=1, help="part 1: alternate N (simulate, graph, composed) triples")
    ap.add_argument("--trace", action="store_true", help="part 1: per-step critical path of the last graph run")
    ap.add_argument("--realtime-deadlines", type=float, default=None, metavar="S",
                    help="only part 2: real-time runs of >= S s (separate and composed)")
    ap.add_argument("--load", action="store_true", help="part 2: one CPU-bound job on the machine during the runs")
    ap.add_argument("--rt-priority", type=int, default=0,
                    help="part 2: SCHED_FIFO priority of the node processes, the composed process (and P-1 of the recorder)")
    ap.add_argument("--executor", action="store_true", help="part 4: wait set vs SingleThreadedExecutor")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    with docs_figures.recorded("bench_graph", args.write_docs):
        return _bench(args)


def _bench(args) -> int:
    os.environ.setdefault("HOME", tempfile.gettempdir())
    os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.environ["HOME"], ".ros", "log"))
    from clutch_ros.graph_run import run_graph

    n = 1 if args.quick else 5
    rt_s = args.realtime_deadlines or (8.45 if args.quick else 60.0)
    n_rt = max(1, math.ceil(rt_s / 8.45 - 1e-9))
    tmp = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    try:
        print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
        if args.realtime_deadlines is not None:
            for mode in ("separate", "composed"):
                _realtime_run(mode, n_rt, tmp, args.load, args.rt_priority)
            print(f"\nload average at end: {os.getloadavg()[0]:.2f}")
            return 0
        # 1. sim-time graphs vs clutch simulate (alternated triples)
        rows = []
        reps = max(1, args.repeats)
        for rep in range(reps):
            last = rep == reps - 1
            sim_s, sim_wall = _simulate(n)
            res, cpu = _graph_once(n, tmp, str(rep), tmp / "trace" if (args.trace and last) else None)
            if not res["completed"]:
                print("lockstep run did not complete", res["node_exit"])
                return 1
            resc = _composed_once(n, tmp, str(rep))
            if not resc["completed"]:
                print("composed lockstep run did not complete", resc["node_exit"], resc["log_dir"])
                return 1
            d, pt, tt = _timing(tmp / f"lockstep_{rep}")
            rtf_step, rtf_c = res["stepping_rtf"], resc["stepping_rtf"]
            rtf_sim = sim_s / sim_wall
            rows.append((rtf_step, rtf_c, rtf_sim))
            print(f"\n1. sim-time lockstep graph, launch1 x {n} ({res['sim_s']:.2f} s simulated, mMPC, FE truth, "
                  f"ROM observer), triple {rep + 1}/{reps}, load {os.getloadavg()[0]:.2f}")
            print(f"   separate processes stepping: {res['stepping_wall_s']:7.2f} s wall -> {rtf_step:6.1f}x real time "
                  f"(target >= 12x); incl. start-up {res['wall_s']:.2f} s -> {res['sim_s'] / res['wall_s']:.1f}x")
            print(f"   composed graph stepping:     {resc['stepping_wall_s']:7.2f} s wall -> {rtf_c:6.1f}x real time "
                  f"(target >= 20x); incl. start-up {resc['wall_s']:.2f} s -> {resc['sim_s'] / resc['wall_s']:.1f}x")
            print(f"   clutch simulate (same):      {sim_wall:7.2f} s wall -> {rtf_sim:6.1f}x")
            print(f"   ratio to simulate (stepping): separate {rtf_step / rtf_sim:.3f}, composed {rtf_c / rtf_sim:.3f}")
            print(f"   separate: plant step+publish p50/p99: {float(pt.get('step_wall_p50_ms', 'nan')):.2f} / "
                  f"{float(pt.get('step_wall_p99_ms', 'nan')):.2f} ms; wait for TCU p50/p99: "
                  f"{float(pt.get('wait_p50_ms', 'nan')):.2f} / {float(pt.get('wait_p99_ms', 'nan')):.2f} ms; "
                  f"controller step p99 {float(tt.get('controller_step_p99_ms', 'nan')):.2f} ms")
            if cpu:
                print("   separate: CPU per step while stepping [ms]: " + ", ".join(f"{k} {v:.2f}" for k, v in cpu.items())
                      + f"; total {sum(cpu.values()):.2f}")
            cc = resc.get("cpu_ms_per_step", {})
            if cc:
                labels = (("tcu_node", "TCU"), ("plant_node step", "plant step"), ("plant_node", "plant command in"),
                          ("thermal_node", "observer"), ("recorder", "recorder"), ("loop", "loop + waits"))
                print("   composed: thread CPU per step [ms]: " + ", ".join(f"{lab} {cc[k]:.2f}" for k, lab in labels
                                                                          if k in cc)
                      + f"; total {resc['cpu_ms_per_step_total']:.2f} (wall per step {resc['stepping_wall_s'] / (res['sim_s'] / 0.01) * 1e3:.2f},"
                      f" in waits {resc.get('wait_wall_ms_per_step', float('nan')):.3f}; "
                      f"{resc.get('spins_per_step', float('nan')):.2f} waits per step)")
        if len(rows) > 1:
            print(f"\n   {len(rows)} triples: separate " + " / ".join(f"{g:.1f}x" for g, _, _ in rows)
                  + ", composed " + " / ".join(f"{c:.1f}x" for _, c, _ in rows)
                  + ", simulate " + " / ".join(f"{s:.1f}x" for _, _, s in rows))
            print(f"   median ratio to simulate: separate {statistics.median(g / s for g, _, s in rows):.3f}, "
                  f"composed {statistics.median(c / s for _, c, s in rows):.3f}")
        if args.trace:
            from clutch_ros.steptrace import critical_path
            print("\n   per-step critical path of the last separate-process graph run (us; CPU = thread CPU time):")
            for label, p50, mean, p90 in critical_path(tmp / "trace"):
                print(f"   {label:55s} p50 {p50:7.1f}  mean {mean:7.1f}  p90 {p90:7.1f}")
        if args.executor:
            _executor_bench()
        if args.lockstep_only:
            print(f"\nload average at end: {os.getloadavg()[0]:.2f}")
            return 0
        # 3. bag overhead (from the last lockstep run)
        msgs = sum(res["messages"].values())
        us_msg, n_msgs = _writer_alone(tmp / f"lockstep_{reps - 1}", tmp)
        print(f"\n3. bag write overhead ({msgs} messages, {res['bag_bytes'] / 1e6:.2f} MB, "
              f"{res['bag_bytes'] / res['sim_s'] / 1e3:.0f} kB per simulated s)")
        print(f"   recorder process CPU: {res['recorder_cpu_s']:.2f} s = {res['recorder_cpu_s'] / res['sim_s'] * 1e3:.1f} ms "
              f"per simulated s (incl. its start-up: imports, rclpy, discovery)")
        print(f"   recorder CPU while stepping: {res.get('recorder_cpu_per_msg_s', float('nan')) * 1e6:.1f} us per message "
              f"(take from DDS + write)")
        print(f"   rosbags writer alone: {us_msg:.1f} us per message ({n_msgs} messages re-written)")
        # 2. real time
        for mode in ("separate", "composed"):
            _realtime_run(mode, n_rt, tmp, args.load, args.rt_priority)
        print(f"\nload average at end: {os.getloadavg()[0]:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
