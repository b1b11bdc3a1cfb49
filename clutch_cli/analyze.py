"""``clutch analyze BAG [BAG ...] [--plots DIR] [--json] [--summary FILE]``: report of graph-run bags.

Reads only the bag (:func:`clutch_analysis.bag.analyze_bag`; no simulation, no ROS
needed) and prints, per engagement: slip time, dissipated energy (eq. 4), peak heat flux
per contact pair, peak interface temperature of the plant's truth and of the observer,
the observer's error, speed tracking error, lock-up jerk and missed control deadlines;
then the faults the nodes reported on ``diagnostics``.  ``--plots DIR`` draws the
paper's figures from the bag (:func:`clutch_analysis.figures.write_figures`: Figs. 6-14
and 16-19) plus the observer against the truth; ``--summary FILE`` writes one Markdown
table of every bag given (the README's main job).  A truncated or corrupt bag: one line
on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from clutch_analysis.bag import analyze_bag, read_bag
from clutch_analysis.figures import write_figures
from clutch_analysis.report import observer_figure, print_report, summary_markdown
from clutch_core.config import ConfigError

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("analyze", help="per-engagement report and figures from a graph run's bag",
                              description="Analyze a rosbag2 written by `clutch run` (reads only the bag).")
    p.add_argument("bag", metavar="BAG", nargs="+", help="rosbag2 directory (or its .mcap file); several: one report each")
    p.add_argument("--plots", metavar="DIR", default=None,
                   help="write the paper's figures into DIR (DIR/<scenario>/ for several bags)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--summary", metavar="FILE", default=None,
                   help="also write a Markdown table (per engagement: slip time, energy, interface "
                        "peak truth vs observer) of all the bags to FILE")
    return p


def _bag_dir(b) -> Path:
    b = Path(b)
    return b.parent if b.is_file() and b.suffix == ".mcap" else b


def run(args) -> int:
    reports = []
    for b in args.bag:
        bag = _bag_dir(b)
        report = analyze_bag(bag)
        if args.plots:
            out = Path(args.plots)
            if len(args.bag) > 1:
                out = out / (report["scenario"] or bag.name)
            _figures(bag, out, report)
        reports.append(report)
    if args.json:
        print(json.dumps(reports[0] if len(reports) == 1 else reports, indent=2))
    else:
        for r in reports:
            print_report(r)
            if "figures" in r:
                print(f"wrote {len(r['figures'])} figures to {Path(r['figures'][0]).parent}/")
    if args.summary:
        text = summary_markdown(reports)
        try:
            Path(args.summary).write_text(text)
        except OSError as exc:
            raise ConfigError(f"{args.summary}: --summary: cannot write ({exc.strerror})") from None
        if not args.json:
            print(text, end="")
    return 0


def _figures(bag: Path, out: Path, report: dict) -> None:
    """The paper's figures from the bag's series, plus the observer against the truth."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: --plots: cannot create ({exc.strerror})") from None
    series = read_bag(bag).series
    valid = series["engagement"] >= 0
    series = {k: v[valid] for k, v in series.items()}
    paths = write_figures(series, out, report["scenario"] or "")
    paths.append(observer_figure(series, out / "observer.png", f"{report['scenario']} - observer vs truth"))
    report["figures"] = [str(p) for p in paths]
