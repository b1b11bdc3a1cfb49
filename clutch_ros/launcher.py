"""Start the graph's nodes as separate processes, each in its own process group (pure; no rclpy).

* :func:`allocate_domain` picks a free ``ROS_DOMAIN_ID`` and holds an ``flock`` on it for the
  run, so parallel runs (tests, benchmarks, users) never share a DDS domain; with
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` discovery also stays on this host.
* :class:`NodeProcess` runs ``python -m <module> --ros-args ...`` with ``process_group=0``:
  a terminal's Ctrl-C reaches only ``clutch run``, which then stops every node group with
  SIGINT, then SIGTERM, then SIGKILL (``ros2 run`` does not forward signals, so signalling a
  group is the only reliable way to reach the Python process behind a wrapper).
"""

from __future__ import annotations

import errno
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Mapping, Sequence
from clutch_core.config import config_dir

__all__ = ["DomainLease", "allocate_domain", "node_env", "NodeProcess", "set_fifo", "set_normal"]

#: ROS_DOMAIN_ID range used for private runs (0 is the default domain users share;
#: 101..232 is the upper valid range on Linux, REP 2000 / DDS port mapping)
DOMAIN_RANGE = range(101, 233)


class DomainLease:
    """A ROS_DOMAIN_ID held by an ``flock`` until :meth:`release`."""

    def __init__(self, domain_id: int, fd: int | None):
        self.domain_id = domain_id
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _lock_dir() -> Path:
    d = Path(tempfile.gettempdir()) / f"clutch_tcu_domains_{os.getuid()}"
    d.mkdir(parents=True, exist_ok=True)
    return d


def allocate_domain(requested: int | None = None) -> DomainLease:
    """Lock a free domain id (``requested`` if given, else the first free one)."""
    ids = [requested] if requested is not None else list(DOMAIN_RANGE)
    if requested is None:
        start = os.getpid() % len(ids)
        ids = ids[start:] + ids[:start]
    d = _lock_dir()
    for i in ids:
        fd = os.open(d / f"{i}.lock", os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN) and requested is None:
                continue
            if requested is not None:
                # an explicitly requested id is used even if another run holds it
                return DomainLease(requested, None)
            raise
        return DomainLease(i, fd)
    raise RuntimeError("no free ROS_DOMAIN_ID in 101..232")


#: BLAS/OpenMP threads of a node process: one.  Each node is pinned to one CPU
#: (``graph.cpu_index``), so more threads only contend; and the last bits of a threaded BLAS
#: sum depend on the thread count, so a node's numbers would depend on the machine's cores and
#: on whatever set these variables before (a Dask LocalCluster sets them in its parent process).
#: A variable the user set is kept.
NUMERIC_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def node_env(domain_id: int, base: Mapping[str, str] | None = None, *, localhost_only: bool = True) -> dict:
    """Environment of a node process: private domain, localhost discovery, log dir set,
    single-threaded numerics (:data:`NUMERIC_THREAD_ENV`)."""
    env = dict(os.environ if base is None else base)
    for k, v in NUMERIC_THREAD_ENV.items():
        env.setdefault(k, v)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    if localhost_only:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    home = env.get("HOME") or tempfile.gettempdir()
    env.setdefault("HOME", home)
    env.setdefault("ROS_LOG_DIR", str(Path(home) / ".ros" / "log"))
    env["PYTHONUNBUFFERED"] = "1"
    prof = fastdds_profiles_file()
    if prof is not None:
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(prof))
    return env


def fastdds_profiles_file() -> Path | None:
    """``config/fastdds_profiles.xml`` (writer heartbeat period; see the file), if present."""
    p = config_dir() / "fastdds_profiles.xml"
    return p if p.is_file() else None


def set_fifo(pid: int, priority: int) -> str:
    """``SCHED_FIFO`` at ``priority`` for every thread of process ``pid`` (threads it creates later
    inherit the policy); -> what was set.  For the real-time mode only (``clutch run --realtime
    --rt-priority P``), once the node has started (its imports and model set-up run as normal
    threads): a FIFO thread runs before every normal one, so a CPU-bound job on the machine no
    longer delays a tick or a DDS delivery.  A lockstep node, which computes all the time, must not
    get it (Linux throttles real-time threads to ``sched_rt_runtime_us``, 95 % of each second, and
    the rest of the machine would wait).  Needs root, CAP_SYS_NICE or ``RLIMIT_RTPRIO`` >=
    ``priority``; refused: the node runs as it would without."""
    if not hasattr(os, "sched_setscheduler") or not os.path.isdir(f"/proc/{pid}/task"):
        return "SCHED_OTHER (no sched_setscheduler)"
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO {priority}"
    except ProcessLookupError:
        return "SCHED_OTHER (process gone)"
    except OSError as exc:
        return f"SCHED_OTHER (SCHED_FIFO refused: {exc.strerror})"


def set_normal(pid: int) -> None:
    """Every thread of process ``pid`` back to ``SCHED_OTHER`` (undoes :func:`set_fifo`)."""
    if not hasattr(os, "sched_setscheduler") or not os.path.isdir(f"/proc/{pid}/task"):
        return
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


class NodeProcess:
    """One node in its own process group; stderr captured to a file for error reporting."""

    def __init__(self, name: str, module: str, ros_args: Sequence[str], env: Mapping[str, str],
                 log_dir: Path, python: str | None = None, executable: str | None = None,
                 cpus: set[int] | None = None):
        """``executable``: run that file (e.g. the ``ros2 run`` wrapper in ``lib/clutch_tcu``)
        instead of ``python -m module``.  ``cpus``: the CPU set the node starts with (the
        launcher's own before it pinned itself; the node then pins itself, ``graph.cpu_index``)."""
        self.name = name
        self.log_path = Path(log_dir) / f"{name}.log"
        if self.log_path.exists():          # a restart appends to the same log
            self._log = open(self.log_path, "ab")
        else:
            self._log = open(self.log_path, "wb")
        head = [executable] if executable else [python or sys.executable, "-m", module]
        cmd = [*head, "--ros-args", "-r", f"__node:={name}", *ros_args]
        self.cmd = cmd
        self.proc = subprocess.Popen(cmd, env=dict(env), stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, process_group=0)
        self.pid = self.proc.pid
        if cpus and hasattr(os, "sched_setaffinity"):
            try:            # the child is still starting Python: no other thread exists yet
                os.sched_setaffinity(self.pid, cpus)
            except OSError:
                pass

    def poll(self) -> int | None:
        return self.proc.poll()

    def signal(self, sig: int) -> None:
        try:
            os.killpg(self.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGINT the group, then SIGTERM, then SIGKILL; returns the exit code."""
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, timeout_s), (signal.SIGKILL, 5.0)):
            if self.proc.poll() is not None:
                break
            self.signal(sig)
            try:
                self.proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        # reap anything left in the group (e.g. a wrapper's child)
        self.signal(signal.SIGKILL) if self.proc.poll() is None else None
        rc = self.proc.wait()
        self._log.close()
        return rc

    def wait(self, timeout_s: float | None = None) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def last_error_line(self) -> str:
        """Last non-empty line of the node's output (its one-line error, if it refused to start)."""
        try:
            self._log.flush()
            lines = [ln.strip() for ln in self.log_path.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return ""
        return lines[-1] if lines else ""

