"""Errors of the project, one class per concern (as rosbags' ``rosbag2/errors.py``).

Every one is *bad input*: its message is one line naming the file (or the source) and the
field, and the ``clutch`` command prints it as ``clutch <cmd>: error: <message>`` with exit
code 2 and no traceback.  They share :class:`InputError` so that a caller that only needs
"bad input" catches one class; a caller that needs to know which input catches its own.
"""

from __future__ import annotations

__all__ = ["InputError", "ConfigError", "MeasuredDataError", "BagError"]


class InputError(ValueError):
    """Bad input of any kind: one line naming the file and the field."""


class ConfigError(InputError):
    """A parameter file, a scenario, a sweep spec or a command-line value is wrong."""


class MeasuredDataError(InputError):
    """A measured-data file (CSV or bag) does not follow the schema of ``config/diagnose.yaml``."""


class BagError(InputError):
    """A rosbag2 directory cannot be read as a record of the node graph."""
