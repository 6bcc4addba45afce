"""The housing's prescribed acceleration in the lumped model (docs/shaker.md): the samples interpolated, and the
inertial load -m a_b on the translational coordinates only. Closed-form responses: tests/comparison/test_shaker.py."""

from __future__ import annotations

import numpy as np
import pytest

from lumped import model
from reducer.design import DEFAULT_DESIGN, load_design
from reducer.errors import DesignError


@pytest.fixture(scope="module")
def params():
    design = load_design(DEFAULT_DESIGN)
    return model.build_params(design, design.case("paper"), support_crank="free")


def test_samples_are_interpolated_linearly_and_held_at_the_ends(params):
    p = model.with_overrides(params, base_t0=0.1, base_rate=1000.0,
                             base_accel=np.array([[1.0, -2.0], [3.0, 0.0], [0.0, 4.0]]))
    assert model.base_acceleration(p, 0.0) == (1.0, -2.0)
    assert model.base_acceleration(p, 0.1005) == pytest.approx((2.0, -1.0))
    assert model.base_acceleration(p, 0.10175) == pytest.approx((0.75, 3.0))
    assert model.base_acceleration(p, 1.0) == (0.0, 4.0)
    assert model.base_acceleration(params, 0.3) == (0.0, 0.0)  # rate 0: none


def test_the_base_acceleration_enters_the_translations_only(params):
    """qddot with a_b minus qddot without: -a_b on x, y of W and of every plate, 0 on every angle and on phi_s."""
    n = model.dof_count(params)
    q, v = np.zeros(n), np.zeros(n)
    p = model.with_overrides(params, base_t0=0.0, base_rate=100.0, base_accel=np.tile([5.0, -7.0], (4, 1)))
    diff = model.acceleration(0.01, q, v, p) - model.acceleration(0.01, q, v, params)
    expected = np.zeros(n)
    for j in [0] + [3 + 3 * i for i in range(params.n_plates)]:
        expected[j], expected[j + 1] = -5.0, 7.0
    np.testing.assert_allclose(diff, expected, atol=1e-9)


def test_one_sample_is_refused(params):
    with pytest.raises(DesignError, match="base_accel: 1 sample"):
        model.with_overrides(params, base_accel=np.zeros((1, 2)))
