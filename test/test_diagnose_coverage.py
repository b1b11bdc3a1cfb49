"""The 95 % intervals of ``clutch diagnose`` cover the truth: over generated cases with a known
parameter value the true value lies inside the reported interval in >= 90 % of them.

Cheap candidate: the pressure term of eq. (1) (``pressure_friction``, one parameter ``beta``), true
value drawn from the generator's realistic range, a short recipe (two heavy launches and a hill
start), the diagnosis restricted to that candidate (``diagnose(..., candidates=...)``) so that the
interval of exactly that fit is tested.  20 cases: with a true coverage of 95 % the chance of fewer
than 18 inside is 7.5 % (binomial), with 80 % it is 79 %.
"""

import numpy as np
import pytest

from clutch_analysis.candidates import CANDIDATES
from clutch_analysis.diagnose import diagnose
from clutch_analysis.generator import draw_effect, generate, load_generator_settings

# 20 generated data sets and fits: ~3-6 min on a shared 2-core machine
pytestmark = [pytest.mark.slow, pytest.mark.long]

N_CASES = 20


def test_the_95_percent_interval_covers_the_true_value_in_at_least_90_percent_of_cases():
    st = load_generator_settings()
    cand = [c for c in CANDIDATES if c.name == "pressure_friction"]
    inside, rows = 0, []
    for seed in range(N_CASES):
        effects = draw_effect("pressure_friction", np.random.default_rng(1000 + seed), st)
        data, _ = generate("heavy*2,hill_start", effects=effects, seed=200 + seed)
        res = diagnose(data, candidates=cand)
        assert res.verdict == "discrepancy"
        c = next(c_ for c_ in res.candidates if c_.name == "pressure_friction")
        assert c.interval is not None, "a supported candidate carries its interval"
        lo, hi = c.interval[0]
        ok = lo <= effects["beta"] <= hi
        inside += int(ok)
        rows.append((effects["beta"], float(c.x[0]), float(lo), float(hi), ok))
    assert inside >= 0.9 * N_CASES, rows
