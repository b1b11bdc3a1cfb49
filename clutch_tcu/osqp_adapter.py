"""The one place that touches OSQP's private API (``osqp.OSQP._solver``, osqp 1.x).

:class:`OsqpAdapter` is the OSQP problem of one :class:`clutch_tcu.qp.LinearMpc`: set up
once through the public ``osqp.OSQP``, then updated, warm-started and solved every control
step.  The per-step calls go straight to the extension object behind ``osqp.OSQP``
(``_solver``) when it has the methods used here: the public wrapper's ``update()`` clamps
``l``/``u`` to ``+-OSQP_INFTY`` (done here the same way, into preallocated buffers) and keeps
a derivative cache, its ``solve()`` copies every info field into a namespace; together
~15 us per step that the MPC does not need.  Same calls into the OSQP C library, same
numbers: ``test/test_osqp_adapter.py`` pins that (fast path active with the installed
osqp, bit-identical to the public API), so an osqp upgrade that changes the private
object fails there, loudly; at run time such an upgrade falls back to the public API.
"""

from __future__ import annotations

import numpy as np
import osqp

__all__ = ["OsqpAdapter", "EXTENSION_METHODS"]

#: what the fast path calls on ``osqp.OSQP()._solver``
EXTENSION_METHODS = ("update_data_vec", "update_data_mat", "warm_start", "solve")


class OsqpAdapter:
    """``osqp.OSQP`` set up with ``P`` (upper triangle), ``q``, ``A``, ``l``, ``u`` and
    ``settings`` (keyword arguments of ``setup``); ``fast=False``: public API only."""

    def __init__(self, P, q, A, l, u, settings: dict, fast: bool = True):
        self.public = osqp.OSQP()
        self.public.setup(P, q, A, l, u, **settings)
        ext = getattr(self.public, "_solver", None) if fast else None
        self.ext = ext if ext is not None and all(hasattr(ext, m) for m in EXTENSION_METHODS) else None
        self._inf = float(osqp.constant("OSQP_INFTY"))
        m = A.shape[0]
        self._l = np.empty(m)      # l, u clamped to +-OSQP_INFTY (as OSQP.update)
        self._u = np.empty(m)

    @property
    def fast(self) -> bool:
        """True: the per-step calls bypass the public wrapper."""
        return self.ext is not None

    def update_vectors(self, q, l, u) -> None:
        """New ``q``, ``l``, ``u`` (``+-inf`` allowed)."""
        ext = self.ext
        if ext is not None:
            np.maximum(l, -self._inf, out=self._l)      # what OSQP.update(q=, l=, u=) passes on
            np.minimum(u, self._inf, out=self._u)
            ext.update_data_vec(q=q, l=self._l, u=self._u)
        else:
            self.public.update(q=q, l=l, u=u)

    def update_constraint_matrix(self, Ax) -> None:
        """New values of ``A`` (same sparsity pattern; OSQP refactors its KKT matrix)."""
        if self.ext is not None:
            self.ext.update_data_mat(P_x=None, P_i=None, A_x=Ax, A_i=None)
        else:
            self.public.update(Ax=Ax)

    def warm_start(self, x, y) -> None:
        (self.ext if self.ext is not None else self.public).warm_start(x, y)

    def solve(self):
        """``(info, x, y)``: ``info`` has ``status_val``, ``status``, ``iter``, ``run_time``;
        ``x``, ``y`` are fresh arrays."""
        ext = self.ext
        if ext is not None:
            ext.solve()
            return ext.info, ext.solution.x, ext.solution.y       # copies
        res = self.public.solve(raise_error=False)
        return res.info, res.x, res.y
