"""Helpers of the ROS graph tests (test_ros_*.py, test_bag_*.py).

The graph runs themselves are the session fixture ``graph_runs`` (``conftest.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def env() -> dict:
    """The environment of a node or ``clutch`` process: HOME and ROS_LOG_DIR set (rcl logs)."""
    e = dict(os.environ)
    home = e.get("HOME") or tempfile.gettempdir()
    e.setdefault("HOME", home)
    e.setdefault("ROS_LOG_DIR", str(Path(home) / ".ros" / "log"))
    return e


def clutch(*args, timeout=300, **popen_kw):
    """Run ``python -m clutch_cli.main ARGS`` (the ``clutch`` entry point) to completion."""
    return subprocess.run([sys.executable, "-m", "clutch_cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, env=env(), cwd=str(REPO), **popen_kw)


def raw_by_topic(bag: Path) -> dict[str, list[bytes]]:
    """The payloads (CDR bytes, header stamps inside) of every topic in the order received.
    Not the log times: they are the recorder's receive time, which in lockstep follows the
    last ``/clock`` and so differs between two runs of identical messages."""
    from clutch_analysis.bag import raw_messages
    out: dict[str, list] = {}
    for topic, _type, _t, raw in raw_messages(bag):
        out.setdefault(topic, []).append(raw)
    return out


def log_tail(res: dict) -> str:
    d = Path(res.get("log_dir", ""))
    parts = []
    for f in sorted(d.glob("*.log")):
        lines = f.read_text(errors="replace").splitlines()[-15:]
        parts.append(f"--- {f.name}\n" + "\n".join(lines))
    return "\n".join(parts)
