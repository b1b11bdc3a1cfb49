"""Dask distributed, the one way the project runs beyond one process.

* :func:`dask_client`: a ``LocalCluster`` sized to the machine (one single-threaded worker process
  per core) by default, or ``Client(address)`` of an existing ``dask scheduler``
  (``--scheduler tcp://host:8786``; its workers each have the project installed).
* :func:`run_tasks`: ``client.submit`` of every item with an explicit key (``pure=False``), then
  ``as_completed``: each result is handed to ``on_result`` as it finishes (the caller writes it to
  disk atomically), with a progress line (count and time left).  A worker that dies mid-task
  loses nothing: the scheduler reschedules its tasks (a key is computed once).  Ctrl-C cancels
  what is left and returns what finished.
* :func:`atomic_write_text`: tmp file + ``os.replace`` in the target's directory.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from distributed import Client, LocalCluster, as_completed

from clutch_core.config import ConfigError

__all__ = ["dask_client", "run_tasks", "TaskRun", "Progress", "atomic_write_text", "default_workers"]


def default_workers() -> int:
    """Workers of the default LocalCluster: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A connected ``distributed.Client`` (closed, with its LocalCluster, on exit)."""
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers: must be >= 1 (got {workers})")
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler: cannot connect to {scheduler} ({' '.join(str(exc).split())})") from None
    else:
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                               dashboard_address=None, host="127.0.0.1")
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class Progress:
    """A progress line on ``stream``: ``label  k/N  [#####.....]  elapsed, time left``.

    On a terminal the line is redrawn; elsewhere a line is printed at most every ``every_s``
    seconds and at the end."""

    def __init__(self, total: int, label: str, stream=None, every_s: float = 5.0):
        self.total, self.label = total, label
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.last = -1e9
        self.every_s = every_s

    def line(self, done: int) -> str:
        el = time.perf_counter() - self.t0
        left = el / done * (self.total - done) if done else float("nan")
        width = 30
        fill = int(width * done / self.total) if self.total else width
        eta = "--:--" if left != left else _mmss(left)
        return (f"{self.label} {done}/{self.total} [{'#' * fill}{'.' * (width - fill)}] "
                f"{_mmss(el)} elapsed, {eta} left")

    def update(self, done: int) -> None:
        now = time.perf_counter()
        final = done >= self.total
        if self.tty:
            self.stream.write("\r" + self.line(done) + ("\n" if final else ""))
            self.stream.flush()
        elif final or now - self.last >= self.every_s:
            self.stream.write(self.line(done) + "\n")
            self.stream.flush()
            self.last = now


def _mmss(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


@dataclass(frozen=True)
class TaskRun:
    done: int                   # results handed to on_result
    failed: tuple               # (key, error line) of tasks the cluster could not run
    interrupted: bool           # Ctrl-C: the rest was cancelled


def run_tasks(client: Client, fn: Callable, items: Sequence, keys: Sequence[str], on_result: Callable,
              progress: Progress | None = None) -> TaskRun:
    """Run ``fn(item)`` for every item on the cluster; ``on_result(item, result)`` as each finishes."""
    by_key = dict(zip(keys, items))
    futures = [client.submit(fn, item, key=key, pure=False) for item, key in zip(items, keys)]
    done, failed = 0, []
    if progress is not None:
        progress.update(0)
    ac = as_completed(futures)
    try:
        for fut in ac:
            if fut.status == "finished":
                on_result(by_key[fut.key], fut.result())
                done += 1
            else:
                exc = fut.exception()
                failed.append((fut.key, f"{exc.__class__.__name__}: {' '.join(str(exc).split())}"))
            fut.release()
            if progress is not None:
                progress.update(done + len(failed))
    except KeyboardInterrupt:
        client.cancel([f for f in futures if not f.done()])
        return TaskRun(done, tuple(failed), True)
    return TaskRun(done, tuple(failed), False)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its directory and ``os.replace``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
