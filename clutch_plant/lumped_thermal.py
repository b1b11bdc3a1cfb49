"""Lumped thermal capacitance model of one clutch contact pair (3 nodes).

A simple RC network standing in for the FE model of ``clutch_thermal`` (same
interface, so it drops out when the FE/ROM model is used)::

    C_i dT_i/dt = q A - G_ib (T_i - T_b) - G_ic (T_i - T_c)        interface node
    C_b dT_b/dt = G_ib (T_i - T_b) - H_b (T_b - T_amb)              pressure-plate bulk
    C_c dT_c/dt = G_ic (T_i - T_c) - H_c (T_c - T_amb)              cushion side of the facing

``q`` is the heat flux generated at the friction surface of one contact pair
(Q / 2 / A, section 4 of the paper); all of it enters the interface node (which holds
the surface layers of both bodies, so no partition is needed at this level).
Capacities and conductances come from the paper's Table 1 materials and the clutch
geometry (see ``lumped_thermal`` in ``config/plant.yaml``); convection h = 20 W/m^2/K
to 298 K as in section 4.  Backward Euler, factored once for the fixed ``dt_s``.

It has no radial resolution: inner, mean and outer temperatures of the
:class:`~clutch_core.interface.ThermalState` are equal.
"""

from __future__ import annotations

import numpy as np

from clutch_core import jit
from clutch_core.interface import ThermalState
from clutch_plant import kernels as K

__all__ = ["LumpedThermalModel"]


class LumpedThermalModel:
    """``LumpedThermalModel(params, dt_s)``; ``reset()``; ``step(heat_flux_w_m2)``; ``state()``.

    ``params`` is the full :class:`~clutch_plant.params.PlantParams` (its
    ``lumped_thermal`` section and the facing area are used).
    """

    kind = "lumped"

    def __init__(self, params, dt_s: float, kernel: str | None = None):
        if not dt_s > 0.0:
            raise ValueError("dt_s must be > 0")
        p = params.lumped_thermal
        self.dt_s = float(dt_s)
        self.area_m2 = params.clutch.area_m2
        self.t_amb = p.ambient_k
        self.t_init = p.initial_k
        c = np.array([p.interface_capacity_j_k, p.bulk_capacity_j_k, p.cushion_capacity_j_k])
        gib, gic = p.interface_bulk_conductance_w_k, p.interface_cushion_conductance_w_k
        hb, hc = p.bulk_convection_w_k, p.cushion_convection_w_k
        k = np.array([[gib + gic, -gib, -gic],
                      [-gib, gib + hb, 0.0],
                      [-gic, 0.0, gic + hc]])
        a = np.diag(c / dt_s) + k
        ainv = np.linalg.inv(a)
        # factor once: T_new = M T_old + u q + w T_amb (plain floats for the step)
        m = ainv @ np.diag(c / dt_s)
        self.kernel = jit.resolve(params.sim.kernel if kernel is None else kernel, "sim.kernel")
        self._pure = self.kernel != "numba"
        seq = tuple if self._pure else np.array
        self._m = seq([float(v) for v in m.ravel()])
        self._u = seq([float(v) for v in ainv[:, 0] * self.area_m2])
        self._w = seq([float(v) for v in ainv @ np.array([0.0, hb, hc])])
        self._step = K.lumped_step if self._pure else jit.compiled(K.lumped_step_entry)
        self.capacity_j_k = tuple(float(v) for v in c)
        self.reset()

    def reset(self) -> None:
        self._t = [self.t_init] * 3 if self._pure else np.full(3, float(self.t_init))

    def step(self, heat_flux_w_m2: float) -> ThermalState:
        """Advance ``dt_s`` with the mean flux per contact pair over the step [W/m^2]."""
        self._step(self._m, self._u, self._w, self.t_amb, self._t, float(heat_flux_w_m2))
        return self.state()

    def state(self) -> ThermalState:
        ti, _, tc = self._t if self._pure else self._t.tolist()
        return ThermalState(ti, ti, ti, tc, tc, tc)

    def stored_heat_j(self) -> float:
        """Heat stored above ambient [J] (for energy checks)."""
        return float(sum(c * (t - self.t_amb) for c, t in zip(self.capacity_j_k, self._t)))
