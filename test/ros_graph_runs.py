"""Helpers of the ROS graph tests (test_ros_*.py, test_bag_*.py): graph runs shared per session.

A graph run costs start-up (three Python processes, FE/ROM/mMPC set-up) plus stepping,
so the runs several test modules read (e.g. the closed-loop bag) are made once per pytest
session and cached here by their arguments.  Every run uses its own private
ROS_DOMAIN_ID (``clutch_ros.launcher.allocate_domain``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
_CACHE: dict = {}
_ROOT = Path(tempfile.mkdtemp(prefix="clutch_ros_tests_"))


def env() -> dict:
    e = dict(os.environ)
    home = e.get("HOME") or str(_ROOT)
    e.setdefault("HOME", home)
    e.setdefault("ROS_LOG_DIR", str(Path(home) / ".ros" / "log"))
    return e


def tmpdir(name: str) -> Path:
    d = _ROOT / name
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    return d


def graph_run(key: str, scenario: str = "launch1", engagements: int = 1, **kw) -> tuple[dict, Path]:
    """(result of run_graph, bag path) for ``key``; made once per session."""
    if key in _CACHE:
        return _CACHE[key]
    from clutch_ros.graph_run import run_graph

    d = tmpdir(key)
    bag = d / "bag"
    os.environ.setdefault("HOME", env()["HOME"])
    os.environ.setdefault("ROS_LOG_DIR", env()["ROS_LOG_DIR"])
    res = run_graph(scenario, engagements, bag, progress=False, log_dir=d / "logs", **kw)
    _CACHE[key] = (res, bag)
    return res, bag


def clutch(*args, timeout=300, **popen_kw):
    """Run ``python -m clutch_cli.main ARGS`` (the ``clutch`` entry point) to completion."""
    return subprocess.run([sys.executable, "-m", "clutch_cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, env=env(), cwd=str(REPO), **popen_kw)


def raw_by_topic(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    from clutch_analysis.bag import raw_messages
    out: dict[str, list] = {}
    for topic, _type, t, raw in raw_messages(bag):
        out.setdefault(topic, []).append((t, raw))
    return out


def log_tail(res: dict) -> str:
    d = Path(res.get("log_dir", ""))
    parts = []
    for f in sorted(d.glob("*.log")):
        lines = f.read_text(errors="replace").splitlines()[-15:]
        parts.append(f"--- {f.name}\n" + "\n".join(lines))
    return "\n".join(parts)
