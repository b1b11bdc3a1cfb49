"""Lumped thermal capacitance model: conservation and the analytic steady state."""

import dataclasses

import pytest

from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.params import load_plant_params


@pytest.fixture(scope="module")
def params():
    return load_plant_params()


def test_heat_is_conserved_without_convection(params):
    lt = dataclasses.replace(params.lumped_thermal, bulk_convection_w_k=0.0, cushion_convection_w_k=0.0)
    model = LumpedThermalModel(dataclasses.replace(params, lumped_thermal=lt), 0.01)
    q, n = 4.0e5, 300
    for _ in range(n):
        model.step(q)
    heat_in = q * params.clutch.area_m2 * 0.01 * n
    assert model.stored_heat_j() == pytest.approx(heat_in, rel=1e-10)


def test_constant_flux_reaches_the_network_steady_state(params):
    # steady state: all heat q A leaves by convection; T_b - T_amb = (qA - H_c (T_c - T_amb)) / H_b,
    # with G_ic (T_i - T_c) = H_c (T_c - T_amb) and G_ib (T_i - T_b) = H_b (T_b - T_amb)
    p = params.lumped_thermal
    model = LumpedThermalModel(params, 5.0)
    q = 1.0e3
    for _ in range(20000):
        st = model.step(q)
    qa = q * params.clutch.area_m2
    gib, gic, hb, hc = (p.interface_bulk_conductance_w_k, p.interface_cushion_conductance_w_k,
                        p.bulk_convection_w_k, p.cushion_convection_w_k)
    # series resistances of the two branches from the interface node to ambient
    r_b = 1 / gib + 1 / hb
    r_c = 1 / gic + 1 / hc
    dti = qa / (1 / r_b + 1 / r_c)
    assert st.interface_mean_k - p.ambient_k == pytest.approx(dti, rel=1e-6)
    assert st.cushion_mean_k - p.ambient_k == pytest.approx(dti / r_c / hc, rel=1e-6)


def test_reset_and_state_shape(params):
    model = LumpedThermalModel(params, 0.01)
    model.step(1e5)
    model.reset()
    st = model.state()
    assert st.interface_inner_k == st.interface_mean_k == st.interface_outer_k == params.lumped_thermal.initial_k
    assert st.clutch_temps().facing_temp_k == st.interface_mean_k
