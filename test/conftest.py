"""Session fixtures shared by the test modules.

``graph_runs``: a graph run (three node processes over DDS, a bag) costs start-up plus
stepping, so the runs several modules read (e.g. the closed-loop bag of
``test_ros_graph.py`` and ``test_bag_readers.py``) are made once per session, keyed by
name, under pytest's session temporary directory.  Every run has its own private
``ROS_DOMAIN_ID`` (``clutch_ros.launcher.allocate_domain``).
"""

from __future__ import annotations

import os

from clutch_ros.launcher import NUMERIC_THREAD_ENV

# the in-process runs compared bit for bit with the node processes use the nodes' single-threaded
# numerics; set before any test module imports numpy
for _k, _v in NUMERIC_THREAD_ENV.items():
    os.environ.setdefault(_k, _v)

import pytest  # noqa: E402

import ros_graph_runs as G  # noqa: E402


@pytest.fixture(scope="session")
def graph_runs(tmp_path_factory):
    """``graph_runs(key, scenario="launch1", engagements=1, **run_graph_kwargs) -> (result, bag)``:
    :func:`clutch_ros.graph_run.run_graph` once per ``key`` and session (the first call's
    arguments make the run; later calls with the same key get it back)."""
    cache: dict[str, tuple[dict, object]] = {}
    env = G.env()
    os.environ.setdefault("HOME", env["HOME"])
    os.environ.setdefault("ROS_LOG_DIR", env["ROS_LOG_DIR"])

    def run(key: str, scenario: str = "launch1", engagements: int = 1, **kw):
        if key not in cache:
            from clutch_ros.graph_run import run_graph

            d = tmp_path_factory.mktemp(key)
            bag = d / "bag"
            res = run_graph(scenario, engagements, bag, progress=False, log_dir=d / "logs", **kw)
            cache[key] = (res, bag)
        return cache[key]

    return run
