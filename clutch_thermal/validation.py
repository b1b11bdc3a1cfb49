"""Reference problems solved with the same solver core (forms of :mod:`clutch_thermal.fe`
and :class:`clutch_thermal.fe.CNStepper`): NAFEMS T3 and closed-form solutions.
"""

from __future__ import annotations

import math

import numpy as np
from skfem import Basis, ElementQuad1, MeshQuad, asm

from clutch_thermal.fe import CNStepper, mass_form, stiffness_form

__all__ = ["nafems_t3", "two_body_semi_infinite_surface_rise", "two_layer_long_time"]


def nafems_t3(n_elem: int = 40, dt_s: float = 0.1, t_end_s: float = 32.0, x_probe_m: float = 0.02) -> float:
    """NAFEMS T3 (one-dimensional transient): rod 0.1 m, k = 35 W/mK, rho c = 7200*440 J/m^3K,
    T = 0 initially and at x = 0.1 m, T(0, t) = 100 sin(pi t / 40) degC; returns T [degC] at
    ``x_probe_m`` at ``t_end_s`` (reference 36.6 degC at x = 0.02 m, t = 32 s).

    Planar 2D strip (one element across, adiabatic sides) = 1D, same forms and CN stepper.
    """
    L = 0.1
    mesh = MeshQuad.init_tensor(np.linspace(0.0, L, n_elem + 1), np.array([0.0, 0.01]))
    basis = Basis(mesh, ElementQuad1())
    M = asm(mass_form(7200.0 * 440.0, axisymmetric=False), basis)
    K = asm(stiffness_form(35.0, axisymmetric=False), basis)
    x = mesh.p[0]
    hot = np.nonzero(np.isclose(x, 0.0))[0]
    cold = np.nonzero(np.isclose(x, L))[0]
    fixed = np.concatenate([hot, cold])
    st = CNStepper(M, K, dt_s, fixed=fixed)
    st.reset(np.zeros(basis.N))
    f = np.zeros(basis.N)

    def g(t):
        return np.concatenate([np.full(hot.size, 100.0 * math.sin(math.pi * t / 40.0)), np.zeros(cold.size)])

    n = int(round(t_end_s / dt_s))
    for k in range(n):
        st.step(f, g_mid=g((k + 0.5) * dt_s), g_next=g((k + 1) * dt_s))
    probe = basis.probes(np.array([[x_probe_m], [0.005]]))
    return float((probe @ st.T)[0])


def two_body_semi_infinite_surface_rise(q_w_m2: float, t_s: float, e1: float, e2: float) -> float:
    """Surface rise of two semi-infinite bodies in contact heated by a constant flux q at the
    contact plane: dT = 2 q sqrt(t / pi) / (e1 + e2), e = sqrt(k rho c)
    (Carslaw & Jaeger 1959, sec. 2.9 eq. (6) with the flux split by effusivity)."""
    return 2.0 * q_w_m2 * math.sqrt(t_s / math.pi) / (e1 + e2)


def two_layer_long_time(q_w_m2: float, t_s: float, layers) -> list[tuple[float, float]]:
    """Long-time (quasi-steady) solution of two finite slabs in perfect contact, flux q at the
    contact plane, adiabatic outer faces: every point warms at beta = q / sum(rho c L); layer i
    at distance s from the contact: T - T0 = beta t + A_i + beta rho_i c_i (s - L_i)^2 / (2 k_i),
    with continuity at s = 0 and zero net energy of the shape (separation of variables, the
    transient modes decay as exp(-pi^2 alpha t / L^2)).

    ``layers``: [(k, rho_c, L), (k, rho_c, L)].  Returns [(rise at the contact, rise at the
    outer face)] for each layer [K].
    """
    (k1, c1, L1), (k2, c2, L2) = layers
    beta = q_w_m2 / (c1 * L1 + c2 * L2)
    a1, a2 = beta * c1 / (2 * k1), beta * c2 / (2 * k2)
    # unknowns A1, A2: A1 + a1 L1^2 = A2 + a2 L2^2 ; c1 (A1 L1 + a1 L1^3/3) + c2 (A2 L2 + a2 L2^3/3) = 0
    Mx = np.array([[1.0, -1.0], [c1 * L1, c2 * L2]])
    rhs = np.array([a2 * L2**2 - a1 * L1**2, -(c1 * a1 * L1**3 + c2 * a2 * L2**3) / 3.0])
    A1, A2 = np.linalg.solve(Mx, rhs)
    return [(beta * t_s + A1 + a1 * L1**2, beta * t_s + A1),
            (beta * t_s + A2 + a2 * L2**2, beta * t_s + A2)]


def single_layer_long_time(q_w_m2: float, t_s: float, k: float, rho_c: float, L: float) -> tuple[float, float]:
    """One slab, flux q on one face, the other adiabatic, long times: (face rise, back rise)."""
    beta = q_w_m2 / (rho_c * L)
    a = beta * rho_c / (2 * k)
    A = -a * L**2 / 3.0
    return beta * t_s + A + a * L**2, beta * t_s + A
