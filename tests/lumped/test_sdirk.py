"""The sdirk integrator's sampled outputs (lumped/integrators/sdirk.py): the output acceleration from the last
stage derivative, and the force elements evaluated inside the integration, against the right-hand side and the
post-processing at the sampled states. Whether the scheme converges: benchmarks/sdirk_convergence.py (too slow
for the suite: a refined run per golden; docs/benchmarks.md)."""

from __future__ import annotations

import numpy as np
import pytest

from lumped import compiled, model, solve
from reducer import kinematics as kin


@pytest.fixture(scope="module")
def ltca_run(design):
    case = design.case("vp360").with_changes(duration_s=0.06, ramp_time_s=0.02)
    p = model.build_params(design, case, stiffness_model="ltca", support_crank="free")
    ds = solve.run(design, case, case_name="t", params=p)
    t = np.array(ds["time"].values)
    Y = np.ascontiguousarray(np.concatenate([ds["displacement"].values, ds["velocity"].values], axis=1))
    q = model.with_overrides(p, pair_state=np.zeros_like(p.pair_state))  # full tooth-pair evaluations
    return ds, t, q, compiled.postprocess_compiled(t, Y, q)


def test_output_acceleration_is_the_last_stage_and_agrees_with_the_rhs(ltca_run):
    """The sampled output acceleration (the stiffly accurate SDIRK's last stage K2) against the right-hand side at
    the sampled state, after the ramp: within 0.5% of its peak-to-peak (the Newton residual times the stiffness;
    measured 0.12% with the tooth pairs), and not identical to it (the output is K2, not f(y))."""
    ds, t, p, post = ltca_run
    acc_f = post[4][:, 2] + p.ratio * p.omega_c * kin.step_ramp_rate(t, p.ramp_time)
    a = ds["output_acceleration"].values
    st = t > 0.03
    dev = np.abs(a - acc_f)[st].max()
    assert dev < 5e-3 * np.ptp(a[st])
    assert dev > 0.0


def test_sample_elements_match_a_full_evaluation(ltca_run):
    """The force elements evaluated inside the integration (where the kept contacts serve them) against a full
    tooth-pair evaluation at the same sampled states: mesh forces and bearing forces within 1e-6 of the mean mesh
    force (the kept contacts' first-order travel; measured 9e-8 for the mesh forces and torques, 0 for the bearing
    forces, which the kept contacts do not enter), the same counts of loaded pairs."""
    ds, t, p, post = ltca_run
    mesh_f, _, bear, cont, _, mesh_w = post
    scale = float(np.abs(mesh_f).mean())
    assert np.abs(ds["mesh_force"].values - mesh_f).max() < 1e-6 * scale
    assert np.abs(ds["bearing_force"].values - bear).max() < 1e-6 * scale
    assert np.abs(ds["mesh_torque"].values - mesh_w[:, :, 2]).max() < 1e-6 * scale * p.rb1
    assert np.array_equal(ds["active_contacts"].values, cont)
