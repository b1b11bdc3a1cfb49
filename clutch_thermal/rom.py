"""Reduced-order thermal model for the observer: Galerkin projection of the FE system.

The FE system of :mod:`clutch_thermal.fe` in deviation from the air temperature,
``theta = T - T_inf`` (``K @ 1 * T_inf = f_amb`` because conduction conserves a uniform
field), is linear with one input::

    M theta' + K theta = b_q q(t),      y = C theta + T_inf

With an ``M``-orthonormal basis ``V`` (n, r) and ``theta ~ V x``: ``x' + Kr x = br q``,
``Kr = V^T K V`` (symmetric positive definite, so the ROM is stable by construction),
``br = V^T b_q``, ``y = C V x + T_inf``.

Basis (``rom.method``):

* ``krylov`` - rational Krylov (moment matching): ``(s_j M + K)^-1 [b_q, C^T]`` for the real
  shifts ``s_j`` of ``rom.shifts_rad_s`` (input and output directions; for this symmetric
  system that matches two moments per shift, Grimme 1997 / Antoulas 2005 ch. 11), plus the
  uniform field (so a uniform initial temperature is represented exactly).
* ``pod`` - proper orthogonal decomposition of the snapshots of a full-model run (training
  flux), ``M``-weighted (Kunisch & Volkwein 2001).

Either set is ``M``-orthonormalised through the eigen-decomposition of its Gram matrix;
directions with relative eigenvalue below ``rom.rel_tol`` are dropped, at most
``rom.max_order`` are kept.  The ROM is stepped with *the same* scheme as the full model
(Crank-Nicolson with the step-mean flux, two implicit-Euler half steps at restarts), so the
ROM-full difference is the projection error alone; each step is one small dense mat-vec,
``[x_new; y_new] = W [1; q; x]``: numpy's (BLAS) by default, or :func:`rom_matvec` compiled by
numba (``rom.kernel``, :mod:`clutch_core.jit`); the two differ by the summation order only
(equal to 1e-12 relative, ``test/test_thermal_models.py``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import splu
import scipy.sparse as sp

from clutch_core import jit
from clutch_core.interface import ThermalState

from clutch_thermal.fe import ContactPairSystem, FullThermalModel, assemble_contact_pair
from clutch_core.geometry import FacingRadii
from clutch_thermal.params import ThermalParams

_INF = float("inf")

__all__ = ["krylov_vectors", "m_orthonormal_basis", "pod_basis", "balanced_truncation", "ReducedThermalModel",
           "rom_matvec"]


@jit.jitable
def rom_matvec(W, u, z):
    """``z = W u`` by rows, summed left to right (the compiled form of the ROM step's mat-vec)."""
    for i in range(W.shape[0]):
        acc = 0.0
        for j in range(W.shape[1]):
            acc += W[i, j] * u[j]
        z[i] = acc


def _rom_step(W_cn, W_ie, u, z, use_ie):
    """One ROM step: ``z = W u`` with the implicit-Euler (restart) or the CN matrix (an entry point)."""
    rom_matvec(W_ie if use_ie else W_cn, u, z)


def krylov_vectors(sys_: ContactPairSystem, shifts, outputs: np.ndarray) -> np.ndarray:
    """Columns ``(s M + K)^-1 [b_q, outputs^T]`` for every shift, plus the uniform field."""
    rhs = np.column_stack([sys_.b_q, outputs.T])
    cols = [np.ones(sys_.n)]
    for s in shifts:
        lu = splu(sp.csc_matrix(s * sys_.M + sys_.K))
        cols.append(lu.solve(rhs))
    return np.column_stack(cols)


def m_orthonormal_basis(X: np.ndarray, M, rel_tol: float, max_order: int) -> np.ndarray:
    """``V`` with ``V^T M V = I`` spanning the dominant part of ``X`` (columns scaled first)."""
    X = X / np.sqrt(np.einsum("ij,ij->j", X, M @ X))[None, :]
    for _ in range(2):   # twice: the second pass repairs round-off of the first
        X = _m_gram_eig_basis(X, M, rel_tol, max_order)
    return X


def _m_gram_eig_basis(X: np.ndarray, M, rel_tol: float, max_order: int) -> np.ndarray:
    """Columns of ``X`` combined along the dominant eigenvectors of its M-Gram matrix, M-orthonormal."""
    G = X.T @ (M @ X)
    lam, U = sla.eigh(0.5 * (G + G.T))
    order = np.argsort(lam)[::-1]
    lam, U = lam[order], U[:, order]
    keep = lam > rel_tol * lam[0]
    keep[max_order:] = False
    return X @ (U[:, keep] / np.sqrt(lam[keep]))


def pod_basis(snapshots_theta: np.ndarray, M, rel_tol: float, max_order: int) -> np.ndarray:
    """M-weighted POD of snapshot columns (deviation from T_inf), plus the uniform field."""
    X = np.column_stack([np.ones(snapshots_theta.shape[0]), snapshots_theta])
    V = _m_gram_eig_basis(X, M, rel_tol, max_order)
    return m_orthonormal_basis(V, M, 1e-14, max_order)


def balanced_truncation(A: np.ndarray, B: np.ndarray, C: np.ndarray, order: int):
    """Square-root balanced truncation of ``x' = A x + B u, y = C x`` (A stable, dense).

    Returns ``(T, Ti, hsv)``: ``x ~ T z``, ``z = Ti x``, Hankel singular values (Moore 1981,
    Antoulas 2005 sec. 7.2).  Gramians by Bartels-Stewart; factors through eigh (robust to
    numerically semi-definite Gramians).
    """
    Pg = sla.solve_continuous_lyapunov(A, -B @ B.T)
    Qg = sla.solve_continuous_lyapunov(A.T, -C.T @ C)

    def sqrt_factor(G):
        lam, U = sla.eigh(0.5 * (G + G.T))
        return U * np.sqrt(np.clip(lam, 0.0, None))[None, :]

    Lp, Lq = sqrt_factor(Pg), sqrt_factor(Qg)
    U, hsv, Vh = sla.svd(Lq.T @ Lp)
    k = min(order, int(np.sum(hsv > hsv[0] * 1e-14)))
    s_isqrt = 1.0 / np.sqrt(hsv[:k])
    T = Lp @ Vh[:k].T * s_isqrt[None, :]
    Ti = (U[:, :k] * s_isqrt[None, :]).T @ Lq.T
    return T, Ti, hsv


class ReducedThermalModel:
    """ROM with the thermal-model shape: ``reset()``, ``step(heat_flux_w_m2)``, ``state()``.

    State-space form ``x' = A x + B q``, field ``theta ~ Phi x`` (n, r).  Also ``outputs()``,
    ``surface_temps()``, ``probe_temps(points_rz)`` (points given at build time via
    ``probes_rz`` are in the output set the basis is built for, hence accurate; others are
    mere projections) and ``field()``.
    """

    kind = "rom"

    def __init__(self, sys_: ContactPairSystem, Phi: np.ndarray, A: np.ndarray, B: np.ndarray,
                 x0: np.ndarray, dt_s: float, info: dict | None = None):
        self.sys = sys_
        self.params = p = sys_.params
        self.dt_s = float(dt_s)
        self.Phi = Phi
        self.order = r = A.shape[0]
        self.info = dict(info or {})
        self.t_inf = p.ambient_temp_k
        self._jump = p.restart_jump_w_m2
        self.kernel = jit.resolve(p.rom.kernel, "rom.kernel")
        self._kstep = jit.compiled(_rom_step) if self.kernel == "numba" else None
        dt = self.dt_s
        I = np.eye(r)
        # same scheme as the full model: CN, and two implicit-Euler half steps at restarts
        Acn = I / dt - 0.5 * A
        G_cn = np.linalg.solve(Acn, I / dt + 0.5 * A)
        h_cn = np.linalg.solve(Acn, B)
        Ah = 2.0 * I / dt - A
        Gh = np.linalg.solve(Ah, 2.0 * I / dt)
        hh = np.linalg.solve(Ah, B)
        G_ie, h_ie = Gh @ Gh, Gh @ hh + hh
        self._Cy = np.ascontiguousarray(sys_.C_out @ Phi)
        self._Cs = np.ascontiguousarray(sys_.C_surf @ Phi)
        # one mat-vec per step: [x_new; y_new] = W @ [1; q; x],
        # W = [[0, h, G], [T_inf, Cy h, Cy G]]
        self._W_cn = self._stack(G_cn, h_cn)
        self._W_ie = self._stack(G_ie, h_ie)
        # two ping-pong buffers laid out [1, q, x (r), y (6)]: no copies in step()
        self._buf = [np.zeros(r + 8), np.zeros(r + 8)]
        self._u = [b[: r + 2] for b in self._buf]
        self._z = [b[2:] for b in self._buf]
        self._xs = [b[2: r + 2] for b in self._buf]
        self._ys = [b[r + 2:] for b in self._buf]
        # (input view, output view, output temps, next buffer) for each current buffer
        self._plan = [(self._u[0], self._z[1], self._ys[1], 1), (self._u[1], self._z[0], self._ys[0], 0)]
        self._x0 = np.asarray(x0, dtype=float)
        self._probe_cache: dict[bytes, np.ndarray] = {}
        self.reset()

    def _stack(self, G, h):
        r = self.order
        W = np.zeros((r + 6, r + 2))
        W[:r, 1] = h
        W[:r, 2:] = G
        W[r:, 0] = self.t_inf
        W[r:, 1] = self._Cy @ h
        W[r:, 2:] = self._Cy @ G
        return W

    @property
    def _x(self) -> np.ndarray:
        return self._xs[self._cur]

    @classmethod
    def build(cls, params: ThermalParams, radii: FacingRadii, dt_s: float | None = None, *,
              refine: float = 1.0, interface_model: str | None = None, probes_rz=None,
              method: str | None = None, training_flux_w_m2=None, order: int | None = None,
              system: ContactPairSystem | None = None) -> "ReducedThermalModel":
        """Build offline from the FE matrices (deterministic; ~0.2 s, no cache needed).

        ``krylov``: rational Krylov Galerkin model (order <= ``rom.max_order``), then
        balanced truncation of that small model to ``order`` (default ``rom.order``).
        ``pod``: POD of a full run on ``training_flux_w_m2``, Galerkin, truncated to ``order``.
        """
        dt = params.dt_s if dt_s is None else dt_s
        sys_ = system if system is not None else assemble_contact_pair(params, radii, refine, interface_model)
        rp = params.rom
        method = rp.method if method is None else method
        order = rp.order if order is None else order
        outs = np.vstack([sys_.C_out, sys_.C_surf])
        if probes_rz is not None:
            outs = np.vstack([outs, sys_.probe_matrix(probes_rz)])
        theta0 = np.full(sys_.n, params.initial_temp_k - params.ambient_temp_k)
        if method == "krylov":
            X = krylov_vectors(sys_, rp.shifts_rad_s, outs)
            V = m_orthonormal_basis(X, sys_.M, rp.rel_tol, rp.max_order)
            Kr = V.T @ (sys_.K @ V)
            A = -0.5 * (Kr + Kr.T)
            B = V.T @ sys_.b_q
            x0 = V.T @ (sys_.M @ theta0)
            Cc = outs @ V
            # inputs of the balancing: the flux, and the initial state as an impulse
            # (each column scaled to a unit steady-state output)
            cols = [B]
            if np.any(x0 != 0.0):
                cols.append(x0)
            Bc = np.column_stack(cols)
            dc = np.abs(Cc @ np.linalg.solve(-A, Bc)).max(axis=0)
            Bc = Bc / np.where(dc > 0, dc, 1.0)[None, :]
            T, Ti, hsv = balanced_truncation(A, Bc, Cc, order)
            info = {"method": "krylov+bt", "krylov_order": V.shape[1], "hsv": hsv}
            return cls(sys_, V @ T, Ti @ A @ T, Ti @ B, Ti @ x0, dt, info)
        if method == "pod":
            if training_flux_w_m2 is None:
                raise ValueError("pod ROM needs training_flux_w_m2 (a flux history at dt_s)")
            full = FullThermalModel(params, radii, dt, system=sys_)
            snaps = []
            for q in training_flux_w_m2:
                full.step(q)
                snaps.append(full.temps - params.ambient_temp_k)
            V = pod_basis(np.column_stack(snaps), sys_.M, rp.rel_tol, order)
            Kr = V.T @ (sys_.K @ V)
            return cls(sys_, V, -0.5 * (Kr + Kr.T), V.T @ sys_.b_q, V.T @ (sys_.M @ theta0), dt,
                       {"method": "pod", "order": V.shape[1]})
        raise ValueError(f"method: {method!r}")

    def reset(self) -> None:
        self._cur = 0
        for b in self._buf:
            b[:] = 0.0
            b[0] = 1.0
        self._xs[0][:] = self._x0
        self._ys[0][:] = self._Cy @ self._x0 + self.t_inf
        self._q_prev = 0.0
        self._restart = True
        self._n_steps = 0

    def step(self, heat_flux_w_m2: float) -> ThermalState:
        q = float(heat_flux_w_m2)
        if not 0.0 <= q < _INF:
            raise ValueError(f"heat_flux_w_m2: must be finite and >= 0, got {q!r}")
        u, z, y, nxt = self._plan[self._cur]
        u[1] = q
        use_ie = self._restart or abs(q - self._q_prev) > self._jump
        if self._kstep is not None:
            self._kstep(self._W_cn, self._W_ie, u, z, use_ie)
        else:
            np.dot(self._W_ie if use_ie else self._W_cn, u, z)
        self._restart = False
        self._cur = nxt
        self._q_prev = q
        self._n_steps += 1
        return ThermalState(*y.tolist())

    @property
    def t_s(self) -> float:
        """Time since reset [s]."""
        return self._n_steps * self.dt_s

    def state(self) -> ThermalState:
        return ThermalState(*self._ys[self._cur].tolist())

    def outputs(self) -> np.ndarray:
        return self._ys[self._cur].copy()

    def surface_temps(self) -> np.ndarray:
        return self._Cs @ self._x + self.t_inf

    def probe_temps(self, points_rz) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points_rz, dtype=float))
        key = pts.tobytes()
        C = self._probe_cache.get(key)
        if C is None:
            C = self.sys.probe_matrix(pts) @ self.Phi
            self._probe_cache[key] = C
        return C @ self._x + self.t_inf

    @property
    def temps(self) -> np.ndarray:
        return self.Phi @ self._x + self.t_inf

    def field(self) -> dict:
        Tfull = self.sys.P @ self.temps
        nf = self.sys.n_facing
        fm, pm = self.sys.facing_basis.mesh, self.sys.plate_basis.mesh
        return {"facing": (fm.p, fm.t, Tfull[:nf]), "plate": (pm.p, pm.t, Tfull[nf:]), "t_s": self.t_s}
