"""Control-oriented driveline model of the mMPC and its affine linearisation.

States ``x = [omega_e, omega_c, y, T_e]`` (engine speed [rad/s], clutch-disc speed
[rad/s], throwout-bearing position [m], engine torque [N m]); inputs
``u = [y_cmd, T_cmd]`` (position command [m], engine torque request [N m]).

Continuous-time dynamics (the plant's engine, actuator and driveline, refs. [16-18] of
the paper; the plant package holds the parameters)::

    J_e  d omega_e/dt = T_e - T_fc                          (engine + flywheel)
    J_d  d omega_c/dt = T_fc - T_L(omega_c)                 (disc + driveline + vehicle, reflected)
    tau_a dy/dt       = y_cmd - y                           (actuator, first-order lag)
    tau_e dT_e/dt     = T_cmd - T_e                         (engine torque lag)

with the clutch torque of eq. (3) while slipping, ``T_fc = sgn(s) T_fc(y, theta_cs,
theta_cm, v_s)`` (``s = omega_e - omega_c``, ``v_s = R_m |s|``), linearised about an
operating point ``(y*, s*)`` at the *current temperature estimate*::

    T_fc ~ T* + a_y (y - y*) + a_s (s - s*),   a_y = dT_fc/dy,  a_s = dT_fc/ds

(from the plant's torque function, so the map of eq. (1)-(3) is defined once, in
:mod:`clutch_plant.clutch_model`).  When locked the two inertias move together,
``(J_e + J_d) d omega/dt = T_e - T_L``; with the clutch open the disc follows the
synchroniser (``d omega_c/dt = (omega_c_target - omega_c) / tau_sync``).  The road load
is linearised in ``omega_c``.  The affine system ``dx/dt = A_c x + B_c u + e_c`` is
discretised exactly (zero-order hold) with the matrix exponential of the augmented
matrix ``[[A_c, B_c, e_c], [0, 0, 0]]``.

The operating position ``y*`` is where the clutch transmits the torque the reference
asks for (the plant model's inverse ``position_for_torque``): linearising there, not at
the measured position, keeps ``a_y`` non-zero while the clutch is still open at the
start of an engagement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PHASE_SLIP", "PHASE_LOCKED", "PHASE_OPEN", "DrivelineConstants",
           "OperatingPoint", "continuous_model", "discretise", "expm_small", "clutch_linearisation",
           "NX", "NU"]

NX, NU = 4, 2
PHASE_SLIP, PHASE_LOCKED, PHASE_OPEN = "slip", "locked", "open"


@dataclass(frozen=True)
class DrivelineConstants:
    """Constants of the control model for one gear (taken from the plant parameters)."""

    engine_inertia_kg_m2: float        # J_e
    driveline_inertia_kg_m2: float     # J_d reflected to the clutch disc in this gear
    actuator_tau_s: float              # tau_a
    engine_tau_s: float                # tau_e
    sync_tau_s: float                  # tau_sync (clutch open, gear change)


@dataclass(frozen=True)
class OperatingPoint:
    """Where the model is linearised."""

    phase: str                 # PHASE_SLIP / PHASE_LOCKED / PHASE_OPEN
    torque_nm: float           # T* = T_fc(y*, s*) signed (engine -> disc positive)
    dtorque_dy_nm_m: float     # a_y
    dtorque_dslip_nm_s: float  # a_s   [N m / (rad/s)]
    y_m: float                 # y*
    slip_rad_s: float          # s*
    load_nm: float             # T_L at omega_c*
    dload_domega_nm_s: float   # dT_L/domega_c
    omega_c_rad_s: float       # omega_c*
    omega_c_target_rad_s: float = 0.0   # synchroniser target (PHASE_OPEN)


def continuous_model(c: DrivelineConstants, op: OperatingPoint):
    """``A_c (4,4), B_c (4,2), e_c (4,)`` of the affine model at ``op`` (SI units)."""
    Ac = np.zeros((NX, NX))
    Bc = np.zeros((NX, NU))
    ec = np.zeros(NX)
    Je, Jd = c.engine_inertia_kg_m2, c.driveline_inertia_kg_m2
    bL = op.dload_domega_nm_s
    L0 = op.load_nm - bL * op.omega_c_rad_s          # T_L ~ L0 + bL omega_c
    if op.phase == PHASE_LOCKED:
        Jt = Je + Jd
        for i in (0, 1):
            Ac[i, 1] = -bL / Jt
            Ac[i, 3] = 1.0 / Jt
            ec[i] = -L0 / Jt
    else:
        ay, a_s = op.dtorque_dy_nm_m, op.dtorque_dslip_nm_s
        T0 = op.torque_nm - ay * op.y_m - a_s * op.slip_rad_s   # T_fc ~ T0 + ay y + as s
        Ac[0, 0] = -a_s / Je
        Ac[0, 1] = a_s / Je
        Ac[0, 2] = -ay / Je
        Ac[0, 3] = 1.0 / Je
        ec[0] = -T0 / Je
        if op.phase == PHASE_OPEN:
            Ac[1, 1] = -1.0 / c.sync_tau_s
            ec[1] = op.omega_c_target_rad_s / c.sync_tau_s
        else:
            Ac[1, 0] = a_s / Jd
            Ac[1, 1] = (-a_s - bL) / Jd
            Ac[1, 2] = ay / Jd
            ec[1] = (T0 - L0) / Jd
    Ac[2, 2] = -1.0 / c.actuator_tau_s
    Bc[2, 0] = 1.0 / c.actuator_tau_s
    Ac[3, 3] = -1.0 / c.engine_tau_s
    Bc[3, 1] = 1.0 / c.engine_tau_s
    return Ac, Bc, ec


_EYES: dict[int, np.ndarray] = {}


def _eye(n: int) -> np.ndarray:
    """Cached read-only identity matrix (used in expressions only, never written)."""
    e = _EYES.get(n)
    if e is None:
        e = _EYES[n] = np.eye(n)
        e.flags.writeable = False
    return e


_PADE6 = (1.0, 1.0 / 2, 5.0 / 44, 1.0 / 66, 1.0 / 792, 1.0 / 15840, 1.0 / 665280)


def expm_small(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small dense matrix: scaling and squaring with the
    diagonal (6, 6) Pade approximant (Moler & Van Loan, "Nineteen dubious ways to
    compute the exponential of a matrix", SIAM Review 45, 2003, method 3).  After
    scaling to ``||M / 2^s||_inf <= 1/2`` the approximant's relative error is below
    ~1e-15; checked against :func:`scipy.linalg.expm` in the tests.  Fewer Python-level
    operations than scipy's general routine for the 7x7 matrices of :func:`discretise`."""
    nrm = float(np.abs(M).sum(axis=1).max())       # same reductions as np.max(np.sum(...))
    s = max(0, int(math.ceil(math.log2(nrm))) + 1) if nrm > 0.5 else 0
    A = M * (0.5 ** s)
    c = _PADE6
    eye = _eye(M.shape[0])
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (c[1] * eye + c[3] * A2 + c[5] * A4)
    V = c[0] * eye + c[2] * A2 + c[4] * A4 + c[6] * A6
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return E


def discretise(Ac, Bc, dt_s: float, x_scale=None, u_scale=None):
    """Exact zero-order-hold discretisation of ``dx/dt = Ac x + Bc u + ec``.

    Returns ``(A, B, G)`` with ``x[k+1] = A x[k] + B u[k] + G ec`` from
    ``expm([[Ac, Bc, I], [0, 0, 0]] dt) = [[A, B, G], [0, I, 0], [0, 0, I]]``, so a new
    affine term ``ec`` needs no new exponential.  With ``x_scale``/``u_scale`` (typical
    sizes) the exponential is taken of the diagonally scaled matrix ``D^-1 M D`` and
    scaled back (the same result; SI matrices mixing metres and N m have entries ~1e5
    that would need many squarings).
    """
    n, m = Bc.shape
    M = np.zeros((2 * n + m, 2 * n + m))
    M[:n, :n] = Ac
    M[:n, n:n + m] = Bc
    M[:n, n + m:] = np.eye(n)
    if x_scale is None:
        E = expm_small(M * dt_s)
    else:
        xs = np.asarray(x_scale, float)
        d = np.concatenate([xs, np.asarray(u_scale, float), xs])
        E = expm_small(M * (dt_s * d[None, :] / d[:, None])) * (d[:, None] / d[None, :])
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:]


def clutch_linearisation(model, y_m: float, cushion_temp_k: float, facing_temp_k: float,
                         slip_rad_s: float, dy_m: float):
    """``(T, a_y, a_s)``: eq. (3) torque (signed with the slip), ``dT/dy`` and ``dT/ds``.

    ``model`` is the plant's :class:`clutch_plant.clutch_model.ClutchModel` (eq. (1)-(3)
    defined once, there).  ``a_y`` is a central difference of step ``dy_m`` (one-sided at
    the open/closed ends of the cushion travel, where the one-sided slope is the one the
    engagement moves into); ``a_s`` is the analytic slope of eq. (2).
    """
    sgn = 1.0 if slip_rad_s >= 0.0 else -1.0
    s = abs(slip_rad_s)
    T, dT_ds = model.capacity_and_slope(y_m, cushion_temp_k, facing_temp_k, s)
    Tp = model.capacity(y_m + dy_m, cushion_temp_k, facing_temp_k, s)
    Tm = model.capacity(y_m - dy_m, cushion_temp_k, facing_temp_k, s)
    if Tm <= 0.0 or Tp == T:                      # at/below the kiss point, or closed
        a_y = max((Tp - T) / dy_m, (T - Tm) / dy_m)
    else:
        a_y = (Tp - Tm) / (2.0 * dy_m)
    return sgn * T, sgn * a_y, dT_ds
