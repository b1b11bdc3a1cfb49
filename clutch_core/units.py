"""Unit conversions (SI everywhere, REP 103; the only non-SI quantities are inputs in degC).

``KELVIN_OFFSET``: T[K] = T[degC] + 273.15 (ISO 80000-5).  Tables given in degC by their
source are stored in degC in ``config/`` (field names ending in ``_c``) and converted with
:func:`c_to_k`; ``sensor_msgs/Temperature`` carries degC by its definition and is converted
at the ROS adapter only.
"""

from __future__ import annotations

__all__ = ["KELVIN_OFFSET", "c_to_k", "k_to_c"]

#: T[K] - T[degC] (ISO 80000-5)
KELVIN_OFFSET = 273.15


def c_to_k(temp_c):
    """degC -> K (scalars or arrays)."""
    return temp_c + KELVIN_OFFSET


def k_to_c(temp_k):
    """K -> degC (scalars or arrays)."""
    return temp_k - KELVIN_OFFSET
