"""Axisymmetric transient conduction of one contact pair by finite elements (scikit-fem).

Strong form in each body (Table 1 materials, isotropic, temperature independent)::

    rho c dT/dt = (1/r) d/dr(k r dT/dr) + d/dz(k dT/dz)

with ``-k dT/dn = h (T - T_inf)`` on every air-exposed face (section 4: h = 20 W/m^2K,
T_inf = 298 K, no radiation), ``dT/dn = 0`` on the disc mid-plane (Figure 15 symmetry) and
the friction flux on ``z = 0, Ri <= r <= Re``.  Weak form with the axisymmetric weight r
(the 2 pi cancels)::

    int rho c T' v r dA + int k grad T . grad v r dA + int_conv h T v r ds
        = int_conv h T_inf v r ds + int_fric q_body v r ds

Interface (section 4): ``charron`` - facing gets ``gamma q`` and the plate ``(1-gamma) q``
with gamma from Charron's eq. (5) (times ``partition_scale``), each body heated by its share;
an optional contact conductance ``h_c`` adds ``int h_c (T_f - T_p)(v_f - v_p) r dr``.
``conjugate`` - the facing and plate nodes on the friction surface are merged (perfect
contact) and the whole flux ``q`` enters the common surface.

``q`` is the flux generated at the friction surface of *one* contact pair, ``Q / 2 / A``
(the plant's ``heat_flux_w_m2``, 50 % of the heat per pair, section 4).

Time integration: Crank-Nicolson with the step-mean flux (second order, exact discrete
energy balance), restarted with two implicit-Euler half steps after ``reset`` and whenever
the flux jumps by more than ``restart_jump_w_m2`` between steps (Rannacher start-up: no
CN ringing at flux onsets); both matrices are factored once (``splu``).  BDF2 was tried
first: with a step-mean input its load sits half a step late and the scheme drops to first
order (docs/thermal.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import Basis, BilinearForm, ElementQuad1, FacetBasis, LinearForm, MeshLine, ElementLineP1, asm
from skfem.helpers import dot, grad

from clutch_core.interface import ThermalState

from clutch_thermal.geometry import ContactPairGeometry, build_geometry
from clutch_core.geometry import FacingRadii
from clutch_thermal.params import ThermalParams, charron_partition

__all__ = [
    "mass_form", "stiffness_form", "robin_form", "robin_load", "CNStepper",
    "ContactPairSystem", "assemble_contact_pair", "FullThermalModel", "OUTPUT_NAMES",
]

OUTPUT_NAMES = ("interface_inner_k", "interface_mean_k", "interface_outer_k",
                "cushion_inner_k", "cushion_mean_k", "cushion_outer_k")


def _weight(w, axisymmetric: bool):
    return w.x[0] if axisymmetric else 1.0


def mass_form(rho_c: float, axisymmetric: bool = True) -> BilinearForm:
    @BilinearForm
    def m(u, v, w):
        return rho_c * u * v * _weight(w, axisymmetric)
    return m


def stiffness_form(k: float, axisymmetric: bool = True) -> BilinearForm:
    @BilinearForm
    def a(u, v, w):
        return k * dot(grad(u), grad(v)) * _weight(w, axisymmetric)
    return a


def robin_form(h: float, axisymmetric: bool = True) -> BilinearForm:
    @BilinearForm
    def b(u, v, w):
        return h * u * v * _weight(w, axisymmetric)
    return b


def robin_load(h: float, t_inf: float, axisymmetric: bool = True) -> LinearForm:
    @LinearForm
    def l(v, w):
        return h * t_inf * v * _weight(w, axisymmetric)
    return l


class CNStepper:
    """``M T' + K T = f`` with Crank-Nicolson, restarted by two implicit-Euler half steps.

    ``f`` is the load *averaged over the step* (the simulator feeds the mean flux of the
    step), which makes CN second order and its energy balance exact.  Crank-Nicolson damps
    the stiff modes excited by a jump of the load poorly (amplification -> -1), so the first
    step after ``reset`` and every step whose load jumps (``restart=True``, decided by the
    caller) is replaced by two implicit-Euler half steps (Rannacher start-up).  The two
    matrices ``M/dt + K/2`` and ``2M/dt + K`` are factored once with ``splu``.

    Optional Dirichlet dofs ``fixed`` with values ``g(t)`` (NAFEMS T3 check) are eliminated.
    Arrays: ``M, K`` (n, n) sparse, ``T`` (n,).
    """

    def __init__(self, M: sp.spmatrix, K: sp.spmatrix, dt_s: float, fixed: np.ndarray | None = None):
        self.dt_s = float(dt_s)
        n = M.shape[0]
        self.n = n
        fixed = np.zeros(0, dtype=int) if fixed is None else np.asarray(fixed, dtype=int)
        free = np.setdiff1d(np.arange(n), fixed)
        self.fixed, self.free = fixed, free
        M, K = sp.csr_matrix(M), sp.csr_matrix(K)
        dt = self.dt_s
        A_cn = (M / dt + 0.5 * K).tocsr()
        self.B_cn = (M / dt - 0.5 * K).tocsr()           # CN right-hand side operator
        A_ie = (2.0 * M / dt + K).tocsr()                 # implicit Euler over dt/2
        self.B_ie = (2.0 * M / dt).tocsr()
        self._lu_cn = splu(sp.csc_matrix(A_cn[free][:, free]))
        self._lu_ie = splu(sp.csc_matrix(A_ie[free][:, free]))
        if fixed.size:
            self._A_cn_fd = A_cn[free][:, fixed]
            self._A_ie_fd = A_ie[free][:, fixed]
        self.T = np.zeros(n)
        self.restart_pending = True

    def reset(self, T0: np.ndarray) -> None:
        self.T = np.array(T0, dtype=float)
        self.restart_pending = True

    def _solve(self, lu, B, A_fd, f, g):
        rhs = B @ self.T + f
        if self.fixed.size == 0:
            return lu.solve(rhs)
        out = np.empty(self.n)
        out[self.free] = lu.solve(rhs[self.free] - A_fd @ g)
        out[self.fixed] = g
        return out

    def step(self, f: np.ndarray, restart: bool = False, g_mid=None, g_next=None) -> np.ndarray:
        """Advance one step with the step-mean load ``f`` (Dirichlet values at mid/end of step)."""
        if restart or self.restart_pending:
            ie_fd = self._A_ie_fd if self.fixed.size else None
            self.T = self._solve(self._lu_ie, self.B_ie, ie_fd, f, g_mid)
            self.T = self._solve(self._lu_ie, self.B_ie, ie_fd, f, g_next)
            self.restart_pending = False
        else:
            cn_fd = self._A_cn_fd if self.fixed.size else None
            self.T = self._solve(self._lu_cn, self.B_cn, cn_fd, f, g_next)
        return self.T


@dataclass
class ContactPairSystem:
    """Assembled linear system of one contact pair, in the solved (possibly merged) dofs.

    ``M T' + K T = f_amb + q * b_q``; ``T_full = P @ T`` gives facing dofs then plate dofs.
    ``C_out`` (6, n) gives the six ThermalState outputs; ``conv_w`` and ``conv_const`` give
    the convected power ``2 pi (conv_w . T - conv_const)`` [W]; ``heat_cap`` (n,) is
    ``M @ 1`` (stored energy ``2 pi heat_cap . (T - T_ref)`` [J]).
    """

    geometry: ContactPairGeometry
    params: ThermalParams
    M: sp.csr_matrix
    K: sp.csr_matrix
    f_amb: np.ndarray
    b_q: np.ndarray
    P: sp.csr_matrix
    C_out: np.ndarray
    conv_w: np.ndarray
    conv_const: float
    heat_cap: np.ndarray
    gamma: float
    facing_basis: Basis
    plate_basis: Basis
    n_facing: int
    C_surf: np.ndarray   # (6, n): facing friction surface at Ri, Rm, Re, then plate surface

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def probe_matrix(self, points_rz: np.ndarray) -> np.ndarray:
        """Dense (npts, n) matrix: temperatures at points (r, z) [m]; z < 0 facing, z >= 0 plate."""
        pts = np.atleast_2d(np.asarray(points_rz, dtype=float))
        if pts.shape[1] != 2:
            raise ValueError("points_rz: expected shape (npts, 2) of (r, z) in m")
        nf = self.n_facing
        nfull = self.P.shape[0]
        rows = np.zeros((len(pts), nfull))
        for i, (r, z) in enumerate(pts):
            body, basis, off = ("facing", self.facing_basis, 0) if z < 0 else ("plate", self.plate_basis, nf)
            mesh = basis.mesh
            lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
            inside = lo[0] - 1e-12 <= r <= hi[0] + 1e-12 and lo[1] - 1e-12 <= z <= hi[1] + 1e-12
            if body == "plate" and inside:
                inside = z <= float(self.geometry.plate_thickness_at(np.clip(r, lo[0], hi[0] - 1e-12))) + 1e-12
            if not inside:
                raise ValueError(f"points_rz[{i}] = ({r:g}, {z:g}) m: outside the {body}")
            # nudge points on the outer boundary inside (probes needs an element that contains them)
            rr = np.clip(r, lo[0] + 1e-12, hi[0] - 1e-12)
            zz = np.clip(z, lo[1] + 1e-12, hi[1] - 1e-12)
            Pm = basis.probes(np.array([[rr], [zz]]))
            row = np.asarray(Pm.todense()).ravel()
            rows[i, off:off + basis.N] = row
        return rows @ self.P.toarray()


def _body_matrices(bm, mat, h, t_inf, axisym=True):
    basis = Basis(bm.mesh, ElementQuad1())
    M = asm(mass_form(mat.rho_c, axisym), basis)
    K = asm(stiffness_form(mat.conductivity_w_mk, axisym), basis)
    fb = FacetBasis(bm.mesh, ElementQuad1(), facets=bm.convective_facets)
    R = asm(robin_form(h, axisym), fb)
    f = asm(robin_load(h, t_inf, axisym), fb)
    conv_w = np.asarray(R.sum(axis=0)).ravel()          # 1^T R: int h T r ds as a row
    return basis, M, K, R, f, conv_w


def _nodes_at(mesh, r_vals, z):
    """Node indices at (r, z) for each r (exact match)."""
    p = mesh.p
    out = []
    for r in r_vals:
        hit = np.nonzero((np.abs(p[0] - r) < 1e-10) & (np.abs(p[1] - z) < 1e-10))[0]
        if hit.size != 1:
            raise RuntimeError(f"no unique node at r={r}, z={z}")
        out.append(hit[0])
    return np.array(out)


def assemble_contact_pair(params: ThermalParams, radii: FacingRadii, refine: float = 1.0,
                          interface_model: str | None = None) -> ContactPairSystem:
    """Assemble M, K, loads and outputs of the contact pair (see module docstring)."""
    geo = build_geometry(params, radii, refine)
    h, t_inf = params.convection_w_m2k, params.ambient_temp_k
    fb_, Mf, Kf, Rf, ff, cwf = _body_matrices(geo.facing, params.facing.material, h, t_inf)
    pb_, Mp, Kp, Rp, fp, cwp = _body_matrices(geo.plate, params.plate.material, h, t_inf)
    nf, npl = Mf.shape[0], Mp.shape[0]
    ri, re, rm = radii.inner_m, radii.outer_m, radii.mean_m

    # friction surface: 1D line mesh on the shared radial nodes, weight r
    r_if = geo.r_grid_m[(geo.r_grid_m >= ri - 1e-12) & (geo.r_grid_m <= re + 1e-12)]
    lbasis = Basis(MeshLine(r_if), ElementLineP1())
    M1 = asm(mass_form(1.0, True), lbasis)             # int u v r dr
    b1 = asm(LinearForm(lambda v, w: v * w.x[0]), lbasis)
    # MeshLine dof order = node order = r_if order
    idx_f = _nodes_at(geo.facing.mesh, r_if, 0.0)
    idx_p = _nodes_at(geo.plate.mesh, r_if, 0.0) + nf
    nfull = nf + npl
    n_if = len(r_if)
    Ef = sp.csr_matrix((np.ones(n_if), (np.arange(n_if), idx_f)), shape=(n_if, nfull))
    Ep = sp.csr_matrix((np.ones(n_if), (np.arange(n_if), idx_p)), shape=(n_if, nfull))

    M = sp.block_diag([Mf, Mp]).tocsr()
    K = sp.block_diag([Kf + Rf, Kp + Rp]).tocsr()
    f_amb = np.concatenate([ff, fp])
    conv_w = np.concatenate([cwf, cwp])
    conv_const = float(f_amb.sum())
    gamma = charron_partition(params.facing.material, params.plate.material)
    model = params.interface.model if interface_model is None else interface_model
    if model == "charron":
        g = min(1.0, gamma * params.interface.partition_scale)
        b_q = g * (Ef.T @ b1) + (1.0 - g) * (Ep.T @ b1)
        hc = params.interface.contact_conductance_w_m2k
        if hc > 0.0:
            D = (Ef - Ep)
            K = (K + hc * (D.T @ M1 @ D)).tocsr()
        P = sp.identity(nfull, format="csr")
        gamma_used = g
    elif model == "conjugate":
        # merge facing interface dofs into the plate's: reduced = all dofs minus idx_f
        keep = np.setdiff1d(np.arange(nfull), idx_f)
        red_of = -np.ones(nfull, dtype=int)
        red_of[keep] = np.arange(len(keep))
        red_of[idx_f] = red_of[idx_p]
        P = sp.csr_matrix((np.ones(nfull), (np.arange(nfull), red_of)), shape=(nfull, len(keep)))
        M = (P.T @ M @ P).tocsr()
        K = (P.T @ K @ P).tocsr()
        f_amb = P.T @ f_amb
        conv_w = P.T @ conv_w
        b_q = P.T @ (Ep.T @ b1)
        gamma_used = float("nan")
    else:
        raise ValueError(f"interface.model: {model!r}")
    heat_cap = np.asarray(M.sum(axis=1)).ravel()

    # outputs at Ri, Rm, Re.  Interface: the contact temperature of the two surfaces,
    # T_c = gamma T_facing + (1 - gamma) T_plate, gamma of eq. (5) (the effusivity-weighted
    # contact temperature of two semi-infinite bodies, Carslaw & Jaeger sec. 2.15); with the
    # conjugate model both surfaces coincide and T_c is the common value.  Cushion side: the
    # facing at z = -t_f (disc mid-plane, where the cushion spring sits).
    C = np.zeros((6, nfull))
    S = np.zeros((6, nfull))   # rows 0-2 facing surface, 3-5 plate surface
    for j, r in enumerate((ri, rm, re)):
        i_f = _nodes_at(geo.facing.mesh, [r], 0.0)[0]
        i_p = _nodes_at(geo.plate.mesh, [r], 0.0)[0] + nf
        C[j, i_f] += gamma
        C[j, i_p] += 1.0 - gamma
        C[3 + j, _nodes_at(geo.facing.mesh, [r], -geo.facing_thickness_m)[0]] = 1.0
        S[j, i_f] = 1.0
        S[3 + j, i_p] = 1.0
    Pd = P.toarray()
    return ContactPairSystem(geo, params, M, K, np.asarray(f_amb).ravel(), np.asarray(b_q).ravel(), P,
                             C @ Pd, np.asarray(conv_w).ravel(), conv_const, heat_cap, gamma_used,
                             fb_, pb_, nf, S @ Pd)


class FullThermalModel:
    """The FE model with the thermal-model shape of docs/architecture.md.

    ``FullThermalModel(params, radii, dt_s)``; ``reset()``; ``step(heat_flux_w_m2) ->
    ThermalState``; ``state()``; ``probe_temps(points_rz)``; ``field()``; ``energy()``.
    """

    kind = "full"

    def __init__(self, params: ThermalParams, radii: FacingRadii, dt_s: float | None = None, *,
                 refine: float = 1.0, interface_model: str | None = None,
                 system: ContactPairSystem | None = None):
        self.params = params
        self.radii = radii
        self.dt_s = float(params.dt_s if dt_s is None else dt_s)
        self.sys = system if system is not None else assemble_contact_pair(params, radii, refine, interface_model)
        s = self.sys
        self._stepper = CNStepper(s.M, s.K, self.dt_s)
        self._jump = params.restart_jump_w_m2
        self._C = np.ascontiguousarray(s.C_out)
        self._area = radii.area_m2
        self._probe_cache: dict[bytes, np.ndarray] = {}
        self.reset()

    # -- shape of docs/architecture.md ------------------------------------------------
    def reset(self) -> None:
        self._stepper.reset(np.full(self.sys.n, self.params.initial_temp_k))
        self.t_s = 0.0
        self._e_in = 0.0
        self._e_conv = 0.0
        self._q_prev = 0.0
        self._y = self._C @ self._stepper.T

    def step(self, heat_flux_w_m2: float) -> ThermalState:
        q = float(heat_flux_w_m2)
        if not np.isfinite(q) or q < 0.0:
            raise ValueError(f"heat_flux_w_m2: must be finite and >= 0, got {q!r}")
        s = self.sys
        p_conv0 = s.conv_w @ self._stepper.T
        T = self._stepper.step(s.f_amb + q * s.b_q, restart=abs(q - self._q_prev) > self._jump)
        self._q_prev = q
        self.t_s += self.dt_s
        self._e_in += self.dt_s * q * self._area
        self._e_conv += self.dt_s * 2.0 * np.pi * (0.5 * (p_conv0 + s.conv_w @ T) - s.conv_const)
        self._y = self._C @ T
        return ThermalState(*self._y.tolist())

    def state(self) -> ThermalState:
        return ThermalState(*self._y.tolist())

    # -- extras ----------------------------------------------------------------------
    @property
    def temps(self) -> np.ndarray:
        """Solved dof temperatures [K] (n,)."""
        return self._stepper.T

    def outputs(self) -> np.ndarray:
        """The six ThermalState values as an array [K], order ``OUTPUT_NAMES``."""
        return self._y.copy()

    def surface_temps(self) -> np.ndarray:
        """Friction-surface temperatures [K]: facing at Ri, Rm, Re, then plate at Ri, Rm, Re."""
        return self.sys.C_surf @ self._stepper.T

    def probe_temps(self, points_rz) -> np.ndarray:
        """Temperatures [K] at points ``(npts, 2)`` of (r, z) [m] (z >= 0: pressure plate)."""
        pts = np.atleast_2d(np.asarray(points_rz, dtype=float))
        key = pts.tobytes()
        C = self._probe_cache.get(key)
        if C is None:
            C = self.sys.probe_matrix(pts)
            self._probe_cache[key] = C
        return C @ self._stepper.T

    def field(self) -> dict:
        """Nodal fields for figures: ``{'facing': (p (2, n), t (4, ne), T (n,)), 'plate': ...}``."""
        Tfull = self.sys.P @ self._stepper.T
        nf = self.sys.n_facing
        fm, pm = self.sys.facing_basis.mesh, self.sys.plate_basis.mesh
        return {"facing": (fm.p, fm.t, Tfull[:nf]), "plate": (pm.p, pm.t, Tfull[nf:]), "t_s": self.t_s}

    def energy(self) -> dict:
        """Energy bookkeeping since reset [J] (whole ring, 2 pi included)."""
        stored = 2.0 * np.pi * float(self.sys.heat_cap @ (self._stepper.T - self.params.initial_temp_k))
        return {"input_j": self._e_in, "convected_j": self._e_conv, "stored_j": stored}
