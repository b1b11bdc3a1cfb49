"""The OSQP solver of one :class:`clutch_tcu.qp.LinearMpc`: generated C code or the Python API.

Two implementations of the same three calls (``bind``, ``update_constraint_matrix``,
``solve_step``), chosen by :func:`make_solver` from ``config/tcu.yaml`` ``osqp.backend``:

* ``codegen``: the problem's own C solver from OSQP's embedded code generation
  (:mod:`clutch_tcu.osqp_codegen`), one ``ctypes`` call per control step;
* ``python``: the public ``osqp.OSQP`` API (``update(q=, l=, u=)``, ``warm_start``,
  ``solve``), the tested fallback;
* ``auto``: ``codegen`` where it can be built (a C compiler exists), else ``python``, with
  one log line (logger ``clutch_tcu.osqp``) naming the reason.

Both run the same OSQP C code on the same data (same set-up, same settings, l/u clamped to
``+-OSQP_INFTY`` as ``OSQP.update`` does); test/test_osqp_adapter.py pins that they give
the same iterates on the bank's QPs.  No private osqp attribute is used.
"""

from __future__ import annotations

import logging

import numpy as np
import osqp

from clutch_tcu.osqp_codegen import CodegenSolver, CodegenUnavailable, build

__all__ = ["BACKENDS", "PythonOsqp", "CodegenSolver", "CodegenUnavailable", "make_solver"]

BACKENDS = ("auto", "codegen", "python")
log = logging.getLogger("clutch_tcu.osqp")
_logged: set[str] = set()


class PythonOsqp:
    """``osqp.OSQP`` set up with ``P`` (upper triangle), ``q``, ``A``, ``l``, ``u`` and
    ``settings`` (keyword arguments of ``setup``), driven through its public API."""

    kind = "python"

    def __init__(self, P, q, A, l, u, settings: dict):
        self.public = osqp.OSQP()
        self.public.setup(P, q, A, l, u, **settings)
        self.n, self.m = A.shape[1], A.shape[0]
        self._bound = None

    def bind(self, q, l, u, x_warm, y_warm) -> None:
        """The arrays :meth:`solve_step` reads (``+-inf`` allowed in ``l``, ``u``)."""
        self._bound = (q, l, u, x_warm, y_warm)

    def update_constraint_matrix(self, Ax) -> None:
        """New values of ``A`` (same sparsity pattern; OSQP refactors its KKT matrix)."""
        self.public.update(Ax=Ax)

    def solve_step(self):
        """Update, warm start, solve: ``(status_val, status, iterations, x, y)``, fresh arrays."""
        q, l, u, xw, yw = self._bound
        s = self.public
        s.update(q=q, l=l, u=u)
        s.warm_start(x=xw, y=yw)
        res = s.solve(raise_error=False)
        info = res.info
        return int(info.status_val), info.status, int(info.iter), res.x, res.y


def _log_once(msg: str) -> None:
    if msg not in _logged:
        _logged.add(msg)
        log.warning(msg)


def make_solver(P, q, A, l, u, settings: dict, backend: str = "auto"):
    """The solver of this problem under ``backend`` (``'auto'``, ``'codegen'``, ``'python'``).

    ``'codegen'`` raises :class:`CodegenUnavailable` when the generated solver cannot be
    built or loaded; ``'auto'`` then falls back to :class:`PythonOsqp` and logs why."""
    if backend not in BACKENDS:
        raise ValueError(f"osqp backend: unknown {backend!r} (one of {', '.join(BACKENDS)})")
    if backend != "python":
        try:
            return CodegenSolver(build(P, q, A, l, u, settings))
        except CodegenUnavailable as exc:
            if backend == "codegen":
                raise
            _log_once(f"clutch_tcu: OSQP generated solver unavailable ({exc}); "
                      "using the Python OSQP API (osqp.backend: auto)")
    return PythonOsqp(P, q, A, l, u, settings)

