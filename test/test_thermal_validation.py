"""Validation of the thermal solver core against reference solutions (issue #3)."""

import dataclasses as dc

import numpy as np
import pytest

from clutch_thermal.fe import FullThermalModel
from clutch_core.geometry import FacingRadii
from clutch_thermal.params import load_thermal_params
from clutch_thermal.validation import (nafems_t3, single_layer_long_time,
                                       two_body_semi_infinite_surface_rise, two_layer_long_time)

RADII = FacingRadii(0.0775, 0.115)   # plant values (config/plant.yaml); fixed here so the test is self-contained


def _params(**over):
    p = load_thermal_params()
    return dc.replace(p, **over)


def test_nafems_t3_temperature_at_32s():
    # NAFEMS T3 (NAFEMS "Standard benchmark tests", T3): 36.6 degC at x = 0.02 m, t = 32 s;
    # tolerance 0.5 % (the benchmark quotes three digits)
    assert nafems_t3(n_elem=40, dt_s=0.1) == pytest.approx(36.6, rel=5e-3)


def test_interface_rise_matches_two_semi_infinite_bodies_at_short_time():
    # Carslaw & Jaeger sec. 2.9: dT = 2 q sqrt(t/pi) / (e1 + e2); t = 0.2 s: penetration
    # 4 sqrt(alpha t) = 1.4 mm (facing, 3.5 mm thick) and 6.3 mm (plate, >= 7 mm thick).
    p = _params(convection_w_m2k=0.0)
    q, dt, n = 2.0e5, 0.001, 200
    e1, e2 = p.facing.material.effusivity, p.plate.material.effusivity
    ref = two_body_semi_infinite_surface_rise(q, n * dt, e1, e2)
    for model in ("conjugate", "charron"):
        m = FullThermalModel(p, RADII, dt, interface_model=model)
        for _ in range(n):
            st = m.step(q)
        rise = st.interface_mean_k - p.initial_temp_k
        # 2 %: first element layer 0.1 mm against a 0.35 mm facing penetration depth
        assert rise == pytest.approx(ref, rel=0.02), model


def _one_d_params():
    # a uniform 5 mm plate (the test's own geometry, independent of the configured section)
    p = load_thermal_params()
    t = 0.005
    plate = dc.replace(p.plate, inner_overhang_m=0.0, outer_overhang_m=0.0,
                       zone_thickness_m=(t,) * len(p.plate.zone_thickness_m))
    return dc.replace(p, convection_w_m2k=0.0, plate=plate), t


def test_conjugate_matches_exact_two_layer_slab_at_long_time():
    # no convection, uniform plate thickness, plate ring = facing ring: the axisymmetric model
    # is exactly 1D in z; after 60 s (> 3 x the facing time L^2/alpha = 20 s) the exact
    # quasi-steady two-layer solution holds; tolerance 0.05 K on rises of ~100 K
    p, L2 = _one_d_params()
    q, dt, t_end = 1.0e5, 0.02, 60.0
    m = FullThermalModel(p, RADII, dt, interface_model="conjugate")
    for _ in range(int(round(t_end / dt))):
        st = m.step(q)
    f, pl = p.facing.material, p.plate.material
    (fac_if, fac_back), _ = two_layer_long_time(q, t_end, [(f.conductivity_w_mk, f.rho_c, p.facing.thickness_m),
                                                           (pl.conductivity_w_mk, pl.rho_c, L2)])
    T0 = p.initial_temp_k
    assert st.interface_mean_k - T0 == pytest.approx(fac_if, abs=0.05)
    assert st.cushion_mean_k - T0 == pytest.approx(fac_back, abs=0.05)
    assert st.interface_inner_k == pytest.approx(st.interface_outer_k, abs=1e-6)  # 1D indeed


def test_charron_bodies_match_exact_single_slabs_at_long_time():
    # pure Charron (h_c = 0): each body is a slab heated by its share gamma q, (1-gamma) q
    p, L2 = _one_d_params()
    q, dt, t_end = 1.0e5, 0.02, 60.0
    m = FullThermalModel(p, RADII, dt, interface_model="charron")
    for _ in range(int(round(t_end / dt))):
        m.step(q)
    g = m.sys.gamma
    f, pl = p.facing.material, p.plate.material
    face_f, back_f = single_layer_long_time(g * q, t_end, f.conductivity_w_mk, f.rho_c, p.facing.thickness_m)
    face_p, _ = single_layer_long_time((1 - g) * q, t_end, pl.conductivity_w_mk, pl.rho_c, L2)
    surf = m.surface_temps() - p.initial_temp_k
    assert surf[1] == pytest.approx(face_f, abs=0.05)
    assert surf[4] == pytest.approx(face_p, abs=0.05)
    assert m.state().cushion_mean_k - p.initial_temp_k == pytest.approx(back_f, abs=0.05)


def _rate(h, err):
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def test_space_convergence_order_is_two():
    # bilinear elements, smooth NAFEMS T3 solution: O(h^2) (fit over 4 meshes vs a fine one)
    ref = nafems_t3(n_elem=640, dt_s=0.02)
    ns = np.array([5, 10, 20, 40])
    err = np.array([abs(nafems_t3(int(n), 0.02) - ref) for n in ns])
    assert _rate(1.0 / ns, err) == pytest.approx(2.0, abs=0.3)


def test_time_convergence_order_is_two():
    # Crank-Nicolson: O(dt^2) (fit over 4 steps vs dt = 1/64 s, same mesh)
    ref = nafems_t3(n_elem=40, dt_s=1.0 / 64)
    dts = np.array([2.0, 1.0, 0.5, 0.25])
    err = np.array([abs(nafems_t3(40, float(d)) - ref) for d in dts])
    assert _rate(dts, err) == pytest.approx(2.0, abs=0.3)
