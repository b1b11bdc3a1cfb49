"""Launch references (clutch_tcu.references): the vectorised horizon versions used by the
mMPC equal the scalar definitions bit for bit, and the scalar ones meet their analytic
properties (smoothstep knots, lock-up with the engine's slope)."""

import numpy as np
import pytest

from clutch_plant.scenario import load_scenario
from clutch_tcu.references import (clutch_speed_reference, clutch_speed_reference_values,
                                   engine_speed_reference, engine_speed_reference_values)

SHIPPED = ["launch1", "launch2", "launch_upshift"]


@pytest.mark.parametrize("name", SHIPPED)
def test_vectorised_references_equal_the_scalar_ones_exactly(name):
    sc = load_scenario(name)
    ts = np.concatenate([np.linspace(-1.0, 12.0, 5001), sc.engine_ref.knot_t_s,
                         [sc.launch.clutch_ref_start_s, sc.launch.lock_s]])
    we = np.array([engine_speed_reference(sc.engine_ref, float(t))[0] for t in ts])
    wc = np.array([clutch_speed_reference(sc, float(t))[0] for t in ts])
    assert np.array_equal(engine_speed_reference_values(sc.engine_ref, ts), we)
    assert np.array_equal(clutch_speed_reference_values(sc, ts), wc)


@pytest.mark.parametrize("name", SHIPPED)
def test_clutch_reference_meets_the_engine_at_lock_up_with_its_slope(name):
    # h(1) = 1, h'(1) = 0: omega_c = omega_e and d omega_c/dt = d omega_e/dt at t_lock
    # (the no-lurch condition); exact up to round-off
    sc = load_scenario(name)
    we, dwe = engine_speed_reference(sc.engine_ref, sc.launch.lock_s)
    wc, dwc = clutch_speed_reference(sc, sc.launch.lock_s)
    assert wc == pytest.approx(we, rel=1e-12)
    assert dwc == pytest.approx(dwe, rel=1e-12, abs=1e-12)
    assert clutch_speed_reference(sc, sc.launch.clutch_ref_start_s)[0] == 0.0
