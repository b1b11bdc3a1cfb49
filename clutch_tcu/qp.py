"""One linear MPC as a sparse OSQP problem, built once, updated in place each step.

Prediction model (one bank member, discrete time, sample ``dt_s``)::

    x[k+1] = A x[k] + B u[k] + e            k = 0 .. N-1          (affine linearisation)

Cost (OSQP form ``1/2 z' P z + q' z``)::

    J = 1/2 sum_{k=1}^{N-1} (x[k]-r[k])' Q (x[k]-r[k])
      + 1/2 (x[N]-r[N])' P_N (x[N]-r[N])                     (terminal, e.g. the DARE solution)
      + 1/2 sum_{k=0}^{N-1} (u[k]-v[k])' R (u[k]-v[k])
      + 1/2 sum_{k=0}^{N-1} (u[k]-u[k-1])' S (u[k]-u[k-1])   (u[-1] = input applied last step)
      + sum_{k=1}^{N} sum_i ( rho1_i s[k,i] + 1/2 rho2_i s[k,i]^2 )
      + 1/2 sum_{k=1}^{N-1} (x[k+1]-2x[k]+x[k-1])' W2 (x[k+1]-2x[k]+x[k-1])   (optional:
        second differences of the states, e.g. the disc speed -> jerk)

Constraints::

    x[0] = x_meas                                               (equality)
    x[k+1] - A x[k] - B u[k] = e                                (equality)
    u_lo[k] <= u[k] <= u_hi[k]                                   (hard: stroke, torque vs speed)
    du_lo <= u[k] - u[k-1] <= du_hi                              (hard: stroke rate, torque rate)
    x[k,i] + s[k,i] >= soft_lo[k,i],  x[k,i] - s[k,i] <= soft_hi[k,i],  s >= 0    (soft)

Only inputs are hard-constrained and ``u[-1]`` is clipped into the first box before the
rate rows are formed, so ``u[k] = clip(u[-1])`` is always feasible: every QP has a
solution whatever the measured state (the states are constrained only softly).  This is
the sparse formulation of the OSQP documentation's MPC example (``examples/mpc.rst``),
extended with an affine term, input-rate rows and slacks.

Implementation:

* The variables are scaled, ``x = D_x x~``, ``u = D_u u~`` (``D`` diagonal, typical
  sizes in rad/s, m, N m) so that OSQP's absolute tolerance means the same thing for
  every variable.
* ``P`` and the sparsity pattern of the constraint matrix are built once.  ``A`` and
  ``B`` are stored as dense blocks (structural entries even where a value is zero), so a
  relinearisation only overwrites ``Ax`` (``OSQP.update(Ax=...)``, same pattern); every
  step updates the vectors ``q``, ``l``, ``u`` only.
* Warm start: the previous primal and dual solution shifted one stage (receding
  horizon), from this member or from the member that solved last (same layout: the
  bank switches members bumplessly); a "hold" guess after :meth:`reset_warm_start`.
* The applied first input is projected onto the first box and rate interval (an ADMM
  iterate meets the hard rows only to eps), so the hard input limits hold exactly.
* ``solve()`` checks the status against :class:`osqp.SolverStatus` and returns
  ``ok=False`` on anything but ``OSQP_SOLVED``; the caller (:mod:`clutch_tcu.mmpc`) then
  applies the shifted previous plan.
* :meth:`LinearMpc.condensed` returns the same QP with the states eliminated (dense
  ``H``, ``f``, inequality rows), for the peer solver DAQP and for high-accuracy checks.

Per-step cost (the OSQP solve is ~0.1 ms, the Python around it must stay small): the
vectors are written in place into preallocated arrays that the solver reads through
pointers bound once, and the solver is the member's own C code from OSQP's embedded code
generation (:mod:`clutch_tcu.osqp_codegen`, ``osqp.backend: codegen``/``auto``) or the
public ``osqp.OSQP`` API (``python``), both behind :mod:`clutch_tcu.osqp_adapter`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from clutch_tcu.osqp_adapter import make_solver
from clutch_tcu.osqp_codegen import SOLVED

__all__ = ["OsqpSettings", "MpcSolution", "MpcInputs", "LinearMpc"]

_INF = np.inf


@dataclass(frozen=True)
class OsqpSettings:
    """OSQP settings the MPC uses (values from ``config/tcu.yaml``)."""

    eps_abs: float
    eps_rel: float
    max_iter: int
    polishing: bool
    rho: float
    adaptive_rho_interval: int      # fixed interval: iterations do not depend on timing
    check_termination: int
    backend: str = "auto"           # 'auto' | 'codegen' | 'python' (clutch_tcu.osqp_adapter)

    def as_kwargs(self) -> dict:
        """Keyword arguments of ``osqp.OSQP.setup`` (the backend is not one)."""
        return dict(eps_abs=self.eps_abs, eps_rel=self.eps_rel, max_iter=self.max_iter,
                    polishing=self.polishing, rho=self.rho,
                    adaptive_rho_interval=self.adaptive_rho_interval,
                    check_termination=self.check_termination, warm_starting=True,
                    verbose=False)


@dataclass(slots=True)
class MpcSolution:
    """Result of one QP solve, in physical units (the state plan and the slacks are
    unscaled from ``z`` when asked for: the controller step uses only the inputs)."""

    ok: bool                # status == OSQP_SOLVED
    status: str             # OSQP's status text
    u0: np.ndarray          # (nu,) first input of the plan
    u_plan: np.ndarray      # (N, nu)
    iterations: int
    solve_time_s: float     # wall time of the solver call (warm start + update + solve)
    wall_time_s: float      # update + solve + Python overhead of this call
    z: np.ndarray           # (n,) scaled solution [x~ | u~ | s~] (NaN if the solver gave none)
    mpc: "LinearMpc"

    @property
    def x_plan(self) -> np.ndarray:
        """(N+1, nx) predicted states."""
        m = self.mpc
        return self.z[:m.n_x].reshape(m.N + 1, m.nx) * m.dx

    @property
    def slack(self) -> np.ndarray:
        """(N, ns) slacks of the soft state bounds."""
        m = self.mpc
        return self.z[m._is:].reshape(m.N, m.ns) * (m.dx[m.soft_idx] if m.ns else 1.0)


class MpcInputs:
    """Preallocated per-step inputs of :meth:`LinearMpc.solve` (physical units, full
    shapes): the arrays the generated solver's C vector assembly reads through pointers
    bound once.  A caller that writes its references and bounds into these arrays and
    passes them to :meth:`LinearMpc.solve` saves the copies; several members of the same
    shapes may share one instance."""

    __slots__ = ("x0", "x_ref", "u_ref", "u_prev", "u_lo", "u_hi", "du_lo", "du_hi",
                 "soft_lo", "soft_hi")

    def __init__(self, N: int, nx: int, nu: int, ns: int):
        self.x0, self.u_prev = np.zeros(nx), np.zeros(nu)
        self.x_ref, self.u_ref = np.zeros((N, nx)), np.zeros((N, nu))
        self.u_lo, self.u_hi = np.zeros((N, nu)), np.zeros((N, nu))
        self.du_lo, self.du_hi = np.zeros(nu), np.zeros(nu)
        self.soft_lo, self.soft_hi = np.full((N, ns), -_INF), np.full((N, ns), _INF)

    def shapes(self):
        return tuple(getattr(self, k).shape for k in self.__slots__)


class LinearMpc:
    """Sparse tracking MPC of one bank member.

    Parameters (physical units; shapes):
        A (nx, nx), B (nx, nu), e (nx,): initial model (may be replaced with
            :meth:`set_model`, which keeps the sparsity pattern).
        horizon: N >= 1 prediction steps.
        Q (nx, nx) state tracking weight (symmetric PSD), P_N (nx, nx) terminal weight,
        R (nu, nu) input weight, S (nu, nu) input-rate weight.
        soft_idx: indices of states with soft bounds; rho1, rho2 (ns,) slack weights
            (linear, quadratic) per soft state.
        x_scale (nx,), u_scale (nu,): typical magnitudes used to scale the variables.
        settings: :class:`OsqpSettings`.
        inputs: :class:`MpcInputs` of these shapes (shared with the caller), else own.

    Vector assembly each step: :meth:`_fill` (numpy, the reference) with the Python OSQP
    backend; with the generated solver the same operations in C (``cg_fill`` of
    ``clutch_tcu/osqp_codegen_shim.c``) on :attr:`inputs`, in the solver's call
    (test/test_osqp_adapter.py pins both equal to 1e-12 on the bank's QPs).
    """

    def __init__(self, A, B, e, horizon: int, Q, P_N, R, S, soft_idx, rho1, rho2,
                 x_scale, u_scale, settings: OsqpSettings, W2=None, inputs: MpcInputs | None = None):
        A = np.asarray(A, float)
        B = np.asarray(B, float)
        self.nx, self.nu = B.shape
        self.N = int(horizon)
        if self.N < 1:
            raise ValueError("horizon must be >= 1")
        self.soft_idx = np.asarray(soft_idx, dtype=int).reshape(-1)
        self.ns = self.soft_idx.size
        self.dx = np.asarray(x_scale, float).reshape(self.nx)
        self.du = np.asarray(u_scale, float).reshape(self.nu)
        self.settings = settings
        nx, nu, N, ns = self.nx, self.nu, self.N, self.ns
        Dx, Du = np.diag(self.dx), np.diag(self.du)
        self.Q = np.asarray(Q, float)
        self.P_N = np.asarray(P_N, float)
        self.R = np.asarray(R, float)
        self.S = np.asarray(S, float)
        self.rho1 = np.asarray(rho1, float).reshape(ns)
        self.rho2 = np.asarray(rho2, float).reshape(ns)
        # scaled weights
        Qs, PNs = Dx @ self.Q @ Dx, Dx @ self.P_N @ Dx
        Rs, Ss = Du @ self.R @ Du, Du @ self.S @ Du
        ds = self.dx[self.soft_idx]
        self._rho1s = self.rho1 * ds
        rho2s = self.rho2 * ds ** 2

        # variable layout z = [x_0..x_N | u_0..u_{N-1} | s_1..s_N]
        self.n_x = nx * (N + 1)
        self.n_u = nu * N
        self.n_s = ns * N
        self.n = self.n_x + self.n_u + self.n_s
        self._ix = 0
        self._iu = self.n_x
        self._is = self.n_x + self.n_u

        # ---- cost Hessian (fixed) ----
        Px = sp.block_diag([sp.csc_matrix((nx, nx))] + [Qs] * (N - 1) + [PNs])
        if W2 is not None and N >= 2:
            # second differences of the states over x_0..x_N (e.g. the disc speed: jerk)
            D2 = (sp.eye(N - 1, N + 1) - 2 * sp.eye(N - 1, N + 1, k=1) + sp.eye(N - 1, N + 1, k=2))
            Px = Px + sp.kron(D2.T @ D2, Dx @ np.asarray(W2, float) @ Dx)
        Ru = sp.kron(sp.eye(N), Rs)
        Dm = sp.eye(N) - sp.eye(N, k=-1)           # difference operator (u_k - u_{k-1})
        Su = sp.kron(Dm.T @ Dm, Ss)
        Ps = sp.diags(np.tile(rho2s, N)) if ns else sp.csc_matrix((0, 0))
        P = sp.block_diag([Px, Ru + Su, Ps], format="csc")
        self._P = sp.triu(P, format="csc")
        self._Qs, self._PNs, self._Rs, self._Ss = Qs, PNs, Rs, Ss

        # ---- constraint matrix: pattern built once, A/B entries are structural ----
        rows, cols, vals = [], [], []
        r = 0
        # x_0 = x_meas
        for i in range(nx):
            rows.append(r + i); cols.append(self._ix + i); vals.append(1.0)
        r += nx
        self._row_dyn = r
        self._ab_slots = []          # positions (in COO order) of A and B entries
        for k in range(N):
            for i in range(nx):
                # -x_{k+1}
                rows.append(r + i); cols.append(self._ix + (k + 1) * nx + i); vals.append(-1.0)
            for i in range(nx):
                for j in range(nx):
                    self._ab_slots.append(len(vals))
                    rows.append(r + i); cols.append(self._ix + k * nx + j); vals.append(0.0)
                for j in range(nu):
                    self._ab_slots.append(len(vals))
                    rows.append(r + i); cols.append(self._iu + k * nu + j); vals.append(0.0)
            r += nx
        self._row_box = r
        for k in range(N):
            for j in range(nu):
                rows.append(r); cols.append(self._iu + k * nu + j); vals.append(1.0); r += 1
        self._row_rate = r
        for k in range(N):
            for j in range(nu):
                rows.append(r); cols.append(self._iu + k * nu + j); vals.append(1.0)
                if k > 0:
                    rows.append(r); cols.append(self._iu + (k - 1) * nu + j); vals.append(-1.0)
                r += 1
        self._row_soft_lo = r
        for k in range(N):
            for m, i in enumerate(self.soft_idx):
                rows.append(r); cols.append(self._ix + (k + 1) * nx + i); vals.append(1.0)
                rows.append(r); cols.append(self._is + k * ns + m); vals.append(1.0)
                r += 1
        self._row_soft_hi = r
        for k in range(N):
            for m, i in enumerate(self.soft_idx):
                rows.append(r); cols.append(self._ix + (k + 1) * nx + i); vals.append(1.0)
                rows.append(r); cols.append(self._is + k * ns + m); vals.append(-1.0)
                r += 1
        self._row_slack = r
        for k in range(N):
            for m in range(ns):
                rows.append(r); cols.append(self._is + k * ns + m); vals.append(1.0); r += 1
        self.m = r
        self._coo_vals = np.asarray(vals, float)
        self.n_matrix_updates = -1          # the set-up call below is not an update
        self._ab_slots = np.asarray(self._ab_slots, dtype=int)
        # permutation COO order -> CSC data order (markers, no explicit zero is dropped)
        marker = sp.coo_matrix((np.arange(1, len(vals) + 1, dtype=float), (rows, cols)),
                               shape=(self.m, self.n)).tocsc()
        marker.sort_indices()
        self._perm = marker.data.astype(int) - 1
        inv = np.empty_like(self._perm)
        inv[self._perm] = np.arange(self._perm.size)
        self._ab_csc = inv[self._ab_slots]             # CSC data positions of the A/B entries
        # the same positions per stage k: row k <- the row-major [A_s | B_s] block
        self._ab_csc_k = self._ab_csc.reshape(N, nx * (nx + nu))
        self._Acsc = marker.copy()
        self._Acsc.data = self._coo_vals[self._perm]

        # ---- vectors ----
        self._l = np.zeros(self.m)
        self._u = np.zeros(self.m)
        self._q = np.zeros(self.n)
        self._l[self._row_slack:] = 0.0
        self._u[self._row_slack:] = _INF
        self._l[self._row_soft_hi:self._row_slack] = -_INF
        self._u[self._row_soft_lo:self._row_soft_hi] = _INF
        if ns:
            self._q[self._is:] = np.tile(self._rho1s, N)

        self._views()
        self._shift_indices()
        self.set_model(A, B, e, _setup=True)
        self.osqp = make_solver(self._P, self._q, self._Acsc, self._l, self._u, settings.as_kwargs(),
                                settings.backend)
        self._x_warm = np.zeros(self.n)      # warm start buffers (shifted solution or hold guess)
        self._y_warm = np.zeros(self.m)
        self.osqp.bind(self._q, self._l, self._u, self._x_warm, self._y_warm)
        if inputs is None:
            inputs = MpcInputs(N, nx, nu, ns)
        elif inputs.shapes() != MpcInputs(N, nx, nu, ns).shapes():
            raise ValueError("inputs: MpcInputs of other shapes")
        self.inputs = inputs
        self._up = np.zeros(nu)
        self.c_fill = getattr(self.osqp, "kind", "") == "codegen"
        if self.c_fill:
            arrays = {k: getattr(inputs, k) for k in MpcInputs.__slots__}
            arrays.update(idx=self._idx, idu=self._idu, ids=np.ascontiguousarray(self._ids),
                          mQsT=self._mQsT, mPNs=np.ascontiguousarray(self._mPNs),
                          mRsT=self._mRsT, Ss=np.ascontiguousarray(self._Ss))
            self._fill_arrays = arrays
            self.osqp.bind_fill(arrays, self._up, (nx, nu, N, ns, self._row_box, self._row_rate,
                                                   self._row_soft_lo, self._row_soft_hi, self._iu))

    # ------------------------------------------------------------------ model
    def set_model(self, A, B, e, _setup: bool = False) -> None:
        """Replace the prediction model (same sparsity pattern: only values change;
        OSQP refactors its KKT matrix)."""
        A = np.asarray(A, float)
        B = np.asarray(B, float)
        self.set_affine(e)
        As = (A * self.dx[None, :]) / self.dx[:, None]
        Bs = (B * self.du[None, :]) / self.dx[:, None]
        block = np.hstack([As, Bs]).ravel()            # row-major (i, [A j.. | B j..])
        self.n_matrix_updates += 1
        self._As, self._Bs = As, Bs
        self.A, self.B = A, B
        self._Acsc.data[self._ab_csc_k] = block            # = np.tile(block, N) at _ab_csc
        if not _setup:
            self.osqp.update_constraint_matrix(self._Acsc.data)

    def set_affine(self, e) -> None:
        """Replace only the affine term ``e`` of the model (a vector: no refactorisation)."""
        e = np.asarray(e, float).reshape(self.nx)
        self.e = e
        self._es = e / self.dx
        self._v_ldyn[...] = -self._es         # every stage (= np.tile(-e_s, N))
        self._v_udyn[...] = self._v_ldyn

    # ------------------------------------------------------------------ solve
    def _shift_indices(self) -> None:
        """Index maps that move a primal/dual solution one stage forward (last stage
        repeated): the warm start of the next step (receding horizon)."""
        nx, nu, N, ns = self.nx, self.nu, self.N, self.ns

        def shifted(start, width, stages):
            k = np.minimum(np.arange(stages) + 1, stages - 1)
            return (start + k[:, None] * width + np.arange(width)[None, :]).ravel()

        self._zshift = np.concatenate([
            shifted(0, nx, N + 1), shifted(self._iu, nu, N), shifted(self._is, ns, N)]).astype(int)
        r_x0 = np.arange(nx)
        self._yshift = np.concatenate([
            r_x0, shifted(self._row_dyn, nx, N), shifted(self._row_box, nu, N),
            shifted(self._row_rate, nu, N), shifted(self._row_soft_lo, ns, N),
            shifted(self._row_soft_hi, ns, N), shifted(self._row_slack, ns, N)]).astype(int)
        self._z_last = None
        self._y_last = None

    def reset_warm_start(self) -> None:
        """Forget the previous solution (next solve starts from the hold guess)."""
        self._z_last = None
        self._y_last = None

    def _views(self) -> None:
        """Reshaped views of the q/l/u segments the per-step update writes into."""
        nx, nu, N, ns = self.nx, self.nu, self.N, self.ns
        q, l, u = self._q, self._l, self._u
        self._v_lx0, self._v_ux0 = l[:nx], u[:nx]
        self._v_ldyn = l[self._row_dyn:self._row_box].reshape(N, nx)
        self._v_udyn = u[self._row_dyn:self._row_box].reshape(N, nx)
        self._v_qx = q[nx:self.n_x].reshape(N, nx)
        self._v_qu = q[self._iu:self._is].reshape(N, nu)
        self._v_lbox = l[self._row_box:self._row_rate].reshape(N, nu)
        self._v_ubox = u[self._row_box:self._row_rate].reshape(N, nu)
        self._v_lrate = l[self._row_rate:self._row_soft_lo].reshape(N, nu)
        self._v_urate = u[self._row_rate:self._row_soft_lo].reshape(N, nu)
        self._v_lsoft = l[self._row_soft_lo:self._row_soft_hi].reshape(N, ns)
        self._v_usoft = u[self._row_soft_hi:self._row_slack].reshape(N, ns)
        self._idx = 1.0 / self.dx
        self._idu = 1.0 / self.du
        self._ids = 1.0 / self.dx[self.soft_idx]
        self._mQsT = -self._Qs.T.copy()
        self._mPNs = -self._PNs
        self._mRsT = -self._Rs.T.copy()
        self._xr = np.empty((N, nx))
        self._vr = np.empty((N, nu))

    def _fill(self, x0, x_ref, u_ref, u_prev, u_lo, u_hi, du_lo, du_hi, soft_lo, soft_hi):
        nx, nu, N, ns = self.nx, self.nu, self.N, self.ns
        idx, idu = self._idx, self._idu
        mul = np.multiply
        # scaled references into preallocated (N, nx) / (N, nu) buffers (broadcast if (nx,))
        xr = mul(x_ref, idx, out=self._xr)
        vr = mul(u_ref, idu, out=self._vr)
        # products written straight into the l/u views (ufunc out=, broadcast over stages)
        lbox, ubox = self._v_lbox, self._v_ubox
        mul(u_lo, idu, out=lbox)
        mul(u_hi, idu, out=ubox)
        up = np.minimum(np.maximum(np.asarray(u_prev, float) * idu, lbox[0]), ubox[0])
        # state tracking: -Q r_k (k = 1..N-1), -P_N r_N; input tracking -R v_k; rate -S u_prev
        np.matmul(xr, self._mQsT, out=self._v_qx)
        self._v_qx[-1] = self._mPNs @ xr[-1]
        np.matmul(vr, self._mRsT, out=self._v_qu)
        self._v_qu[0] -= self._Ss @ up
        mul(x0, idx, out=self._v_lx0)
        self._v_ux0[...] = self._v_lx0
        mul(du_lo, idu, out=self._v_lrate)
        mul(du_hi, idu, out=self._v_urate)
        self._v_lrate[0] += up
        self._v_urate[0] += up
        if ns:
            mul(soft_lo, self._ids, out=self._v_lsoft)
            mul(soft_hi, self._ids, out=self._v_usoft)
        return up

    def solve(self, x0, x_ref, u_ref, u_prev, u_lo, u_hi, du_lo, du_hi,
              soft_lo=None, soft_hi=None, warm_from: "LinearMpc | None" = None) -> MpcSolution:
        """Update the vectors and solve.

        ``x_ref`` (N, nx) or (nx,): references r[1..N]; ``u_ref`` (N, nu) or (nu,);
        ``u_prev`` (nu,): input applied last step; ``u_lo``/``u_hi`` (N, nu) or (nu,);
        ``du_lo``/``du_hi`` (nu,): per-step input change bounds; ``soft_lo``/``soft_hi``
        (N, ns) or (ns,) bounds of the soft states (``-inf``/``inf`` for none).
        Warm start: the previous primal/dual solution shifted one stage, taken from
        ``warm_from`` (another member with the same layout: bumpless switching) or from
        this member; without either (first step after :meth:`reset_warm_start`) a
        "hold" guess: ``x_k = x0``, ``u_k = u_prev``, zero slacks and duals.
        """
        t0 = time.perf_counter()
        if soft_lo is None:
            soft_lo = -_INF
        if soft_hi is None:
            soft_hi = _INF
        src = warm_from if warm_from is not None else self
        shifted = src._z_last is not None and src.n == self.n and src.m == self.m
        if self.c_fill:
            # inputs into the bound arrays (nothing to copy where the caller wrote them)
            inp = self.inputs
            for buf, a in ((inp.x0, x0), (inp.x_ref, x_ref), (inp.u_ref, u_ref),
                           (inp.u_prev, u_prev), (inp.u_lo, u_lo), (inp.u_hi, u_hi),
                           (inp.du_lo, du_lo), (inp.du_hi, du_hi), (inp.soft_lo, soft_lo),
                           (inp.soft_hi, soft_hi)):
                if a is not buf:
                    np.copyto(buf, a)
            up = self._up
            if not shifted:
                self.osqp.fill()
        else:
            up = self._fill(x0, x_ref, u_ref, u_prev, u_lo, u_hi, du_lo, du_hi, soft_lo, soft_hi)
        t1 = time.perf_counter()
        if shifted:
            np.take(src._z_last, self._zshift, out=self._x_warm)
            np.take(src._y_last, self._yshift, out=self._y_warm)
        else:
            xw = self._x_warm
            xw[self.n_x:] = 0.0
            xw[:self.n_x].reshape(self.N + 1, self.nx)[...] = self._l[:self.nx]
            xw[self._iu:self._is].reshape(self.N, self.nu)[...] = up
            self._y_warm[...] = 0.0
        if self.c_fill:
            status_val, status, iters, x, y = self.osqp.fill_step(shifted)
        else:
            status_val, status, iters, x, y = self.osqp.solve_step()
        ok = status_val == SOLVED
        x_finite = math.isfinite(x.sum())       # a NaN/inf entry makes the sum NaN/inf
        if x_finite and math.isfinite(y.sum()):
            # even an unfinished iterate is a better next start than the hold guess
            self._z_last, self._y_last = x, y
        else:
            self._z_last = self._y_last = None
        sol = self._unpack(x, ok, status, iters, time.perf_counter() - t1, 0.0, finite=x_finite)
        # the applied input satisfies the hard rows exactly: project u0 (an ADMM iterate
        # meets them only to eps) onto [u_lo, u_hi] and [u_prev + du_lo, u_prev + du_hi]
        sol.u0 = self.project_first_input(sol.u0, up * self.du, u_lo, u_hi, du_lo, du_hi)
        sol.wall_time_s = time.perf_counter() - t0
        return sol

    def _first_row(self, a):
        """Row 0 of ``a`` broadcast to (N, nu) (no broadcast for a float (N, nu) array)."""
        if type(a) is np.ndarray and a.dtype == np.float64 and a.shape == (self.N, self.nu):
            return a[0]
        return np.broadcast_to(np.asarray(a, float), (self.N, self.nu))[0]

    def project_first_input(self, u0, u_prev_clipped, u_lo, u_hi, du_lo, du_hi) -> np.ndarray:
        """Clip ``u0`` into the intersection of the first box and the rate interval."""
        lo = np.maximum(self._first_row(u_lo), u_prev_clipped + np.asarray(du_lo, float))
        hi = np.minimum(self._first_row(u_hi), u_prev_clipped + np.asarray(du_hi, float))
        return np.minimum(np.maximum(u0, lo), hi)

    def _unpack(self, z, ok, status, iters, run_time, wall, finite=None) -> MpcSolution:
        """``finite``: whether ``z`` is all finite, if the caller checked it already."""
        if finite is None:
            finite = z is not None and bool(np.isfinite(z).all())
        if not finite:
            z = np.full(self.n, np.nan)
            ok = False
        up = z[self._iu:self._is].reshape(self.N, self.nu) * self.du
        return MpcSolution(ok=bool(ok), status=str(status), u0=up[0].copy(), u_plan=up,
                           iterations=iters, solve_time_s=run_time, wall_time_s=wall, z=z, mpc=self)

    # ------------------------------------------------------------------ peers
    def qp_data(self):
        """Current QP in OSQP form (scaled): ``P`` (upper), ``q``, ``A``, ``l``, ``u``."""
        return self._P.copy(), self._q.copy(), self._Acsc.copy(), self._l.copy(), self._u.copy()

    def condensed(self):
        """The current QP with states eliminated (scaled variables ``w = [u~, s~]``).

        Returns ``H, f, C, lo, hi, M, m0`` with ``min 1/2 w'Hw + f'w`` s.t.
        ``lo <= C w <= hi`` and the stacked states ``x~[1..N] = M w + m0``.  Same
        minimiser as the sparse problem (the equality rows are solved exactly).
        """
        nx, nu, N, ns = self.nx, self.nu, self.N, self.ns
        As, Bs, es = self._As, self._Bs, self._es
        x0 = self._l[:nx]
        nw = self.n_u + self.n_s
        M = np.zeros((N * nx, nw))
        m0 = np.zeros(N * nx)
        xk = x0.copy()
        for k in range(N):            # free response x_{k+1} = A x_k + e
            xk = As @ xk + es
            m0[k * nx:(k + 1) * nx] = xk
        Apow = [np.eye(nx)]
        for _ in range(N):
            Apow.append(As @ Apow[-1])
        for k in range(N):            # row block x_{k+1}
            for j in range(k + 1):    # input u_j
                M[k * nx:(k + 1) * nx, j * nu:(j + 1) * nu] = Apow[k - j] @ Bs
        # full-space cost restricted: z = T w + t
        T = np.zeros((self.n, nw))
        t = np.zeros(self.n)
        t[:nx] = x0
        T[nx:self.n_x] = M
        t[nx:self.n_x] = m0
        T[self._iu:, :] = np.eye(nw)
        Pfull = (self._P + sp.triu(self._P, k=1).T).toarray()
        H = T.T @ Pfull @ T
        f = T.T @ (Pfull @ t + self._q)
        Aful = self._Acsc.toarray()[self._row_box:]
        C = Aful @ T
        off = Aful @ t
        lo = self._l[self._row_box:] - off
        hi = self._u[self._row_box:] - off
        return 0.5 * (H + H.T), f, C, lo, hi, M, m0
