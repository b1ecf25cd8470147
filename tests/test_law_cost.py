"""benchmarks/law_cost.py times the laws themselves: its loop gives the thrust that ``update`` gives.

The benchmark cuts ``uv.simulate``'s batch loop down to the law (the same inlined law, the
memory layout in blocks ``S[block, slot, vehicle]``); its figures mean something only if that
loop runs each law, options and memory included, as the controller does.
"""

import pathlib
import sys

import numpy as np
import pytest

import uuvlib as uv

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import law_cost  # noqa: E402

M = uv.VehicleParams()


@pytest.mark.parametrize("label, make", law_cost.CASES, ids=[c[0] for c in law_cost.CASES])
def test_the_timed_loop_gives_the_thrust_of_update_sample_after_sample(label, make):
    rng = np.random.default_rng(7)
    n = 37                                      # not a multiple of any vector width
    # states from rest to saturating errors, so that every branch of the laws is taken by some vehicle
    p = rng.uniform(-3.0, 3.0, n)
    v = rng.uniform(-2.0, 2.0, n)
    ref = make(M)
    ref.reset()
    for samples in (1, 2, 5):
        got, _, _ = law_cost.thrust(make(M), p, v, 1.0, samples)
        ref.reset()
        for _ in range(samples):
            want = ref.update((p, v), 1.0)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12,
                                   err_msg=f"{label}: after {samples} samples")
