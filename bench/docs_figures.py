"""``--write-docs`` of the benches: what a bench prints also goes to ``docs/figures/<bench>.md``.

The README and the docs quote the figures of these files instead of copying numbers by
hand, so every quoted figure names the command that measured it and the machine's load
while it ran.  Usage in a bench::

    with docs_figures.recorded("bench_plant", args.write_docs):
        ...the bench's prints...
"""

from __future__ import annotations

import contextlib
import io
import os
import shlex
import sys
from pathlib import Path

FIGURES_DIR = Path(__file__).resolve().parent.parent / "docs" / "figures"


def add_argument(parser) -> None:
    """The benches' ``--write-docs`` option."""
    parser.add_argument("--write-docs", action="store_true",
                        help=f"also write what is printed to {FIGURES_DIR.relative_to(FIGURES_DIR.parent.parent)}"
                             "/<bench>.md (quoted by the README and docs)")


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, s):
        for st in self.streams:
            st.write(s)
        return len(s)

    def flush(self):
        for st in self.streams:
            st.flush()


def _markdown(out: str) -> str:
    """Printed output as markdown: runs of table rows (lines starting with ``|``) as they are,
    everything else in ``text`` blocks."""
    parts: list[str] = []
    block: list[str] = []
    table = None
    for line in out.rstrip().splitlines() + [None]:
        is_row = line is not None and line.startswith("|")
        if line is None or (table is not None and is_row != table):
            body = "\n".join(block).strip("\n")
            if body:
                parts.append(body if table else f"```text\n{body}\n```")
            block = []
        if line is None:
            break
        table = is_row
        block.append(line)
    return "\n\n".join(parts)


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.2f} (1 min) / {five:.2f} (5 min) on {os.cpu_count()} CPUs"


@contextlib.contextmanager
def recorded(bench: str, enabled: bool):
    """Tee stdout into ``docs/figures/<bench>.md`` (with the command and the load at the start
    and at the end) when ``enabled``; otherwise do nothing."""
    if not enabled:
        yield
        return
    buf = io.StringIO()
    load0 = _load()
    old = sys.stdout
    sys.stdout = _Tee(old, buf)
    try:
        yield
    finally:
        sys.stdout = old
    argv = [a for a in sys.argv[1:] if a != "--write-docs"]
    cmd = shlex.join([".venv/bin/python", f"bench/{bench}.py", *argv, "--write-docs"])
    text = (f"# `{bench}` figures\n\n"
            f"Written by `{cmd}` (do not edit: run it again).\n\n"
            f"Load average at the start: {load0}; at the end: {_load()}.\n\n"
            f"{_markdown(buf.getvalue())}\n")
    FIGURES_DIR.mkdir(parents=True, exist_ok=True)
    path = FIGURES_DIR / f"{bench}.md"
    path.write_text(text)
    print(f"wrote {path}", file=old)
