"""Reaction-wheel cluster: geometry of the presets, allocation at the limits, errors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexslew import SimulationError
from flexslew.three_axis import BodyTorque, WheelCluster
from flexslew.three_axis._kernels3 import limit_body

vec3 = st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3).map(np.array)


def test_pyramid_geometry():
    # truth: closed form; unit spin axes at the cant from the x-y plane, and the default cant
    # atan(1/sqrt 2) gives G G^T = (4/3) I (equal capacity about every axis)
    c = math.radians(20.0)
    G = WheelCluster.pyramid(c).axes
    np.testing.assert_allclose(np.linalg.norm(G, axis=0), 1.0, rtol=1e-15)
    np.testing.assert_allclose(G[2], math.sin(c), rtol=1e-15)
    np.testing.assert_allclose(WheelCluster.pyramid().axes @ WheelCluster.pyramid().axes.T,
                               4.0 / 3.0 * np.eye(3), atol=1e-14)
    np.testing.assert_allclose(WheelCluster.pyramid(axis="x").axes[0], math.sin(math.atan(
        1 / math.sqrt(2))), rtol=1e-14)


@settings(max_examples=150, deadline=None)
@given(tau=vec3)
def test_unlimited_allocation_delivers_the_command(tau):
    # truth: G G^+ = I for a spanning cluster, so -G u = tau_c when no limit acts
    wh = WheelCluster.pyramid(torque_limit=1e9)
    u = wh.allocate(tau)
    np.testing.assert_allclose(-wh.axes @ u, tau, atol=1e-12 * (1 + np.abs(tau).max()))


@settings(max_examples=150, deadline=None)
@given(tau=vec3, lim=st.floats(0.01, 1.0))
def test_scaled_allocation_keeps_direction_and_limits(tau, lim):
    wh = WheelCluster.pyramid(torque_limit=lim)
    u = wh.allocate(tau)
    u_free = -wh.pinv @ tau
    assert np.abs(u).max() <= lim * (1 + 1e-12)
    if np.abs(u_free).max() > lim:                 # a limit acts: exactly at it, scaled
        assert np.abs(u).max() == pytest.approx(lim, rel=1e-12)
    s = np.abs(u).max() / max(np.abs(u_free).max(), 1e-300)
    np.testing.assert_allclose(u, s * u_free, atol=1e-12)      # one factor: same direction


@settings(max_examples=150, deadline=None)
@given(tau=vec3, lim=st.floats(0.01, 1.0))
def test_clipped_allocation_clips_each_wheel(tau, lim):
    wh = WheelCluster.pyramid(torque_limit=lim, allocation="clip")
    u = wh.allocate(tau)
    np.testing.assert_allclose(u, np.clip(-wh.pinv @ tau, -lim, lim), rtol=0, atol=1e-14)


def test_momentum_limit():
    # a wheel at its momentum limit cannot push further: "scale" stops the whole command,
    # "clip" only that wheel; pushing back inward is allowed; the room left is used exactly
    G = np.eye(3)
    tau = np.array([-0.1, -0.1, -0.1])                 # u = +0.1 on every wheel
    sc = WheelCluster(G, torque_limit=1.0, momentum_limit=1.0)
    cl = WheelCluster(G, torque_limit=1.0, momentum_limit=1.0, allocation="clip")
    h = np.array([1.0, 0.0, -1.0])
    np.testing.assert_array_equal(sc.allocate(tau, h, 0.1), 0.0)
    np.testing.assert_allclose(cl.allocate(tau, h, 0.1), [0.0, 0.1, 0.1])
    h = np.array([0.995, 0.0, 0.0])                    # room 0.005 N m s in 0.1 s: u <= 0.05
    np.testing.assert_allclose(sc.allocate(tau, h, 0.1), [0.05, 0.05, 0.05], rtol=1e-12)
    np.testing.assert_allclose(cl.allocate(tau, h, 0.1), [0.05, 0.1, 0.1], rtol=1e-12)


def test_body_torque_scale_and_clip():
    T = np.empty(3)
    assert limit_body(np.array([1.0, 0.25, -0.5]), np.full(3, 0.5), 0, T) == 1
    np.testing.assert_allclose(T, [0.5, 0.125, -0.25], rtol=1e-15)
    assert limit_body(np.array([1.0, 0.25, -0.5]), np.full(3, 0.5), 1, T) == 1
    np.testing.assert_array_equal(T, [0.5, 0.25, -0.5])
    assert limit_body(np.array([0.1, 0.2, 0.3]), np.full(3, 0.5), 0, T) == 0


@pytest.mark.parametrize("kw, words", [
    (dict(axes=np.array([[1.0, 0, 1], [0, 1, 1], [0, 0, 0]])), ["span", "three"]),
    (dict(axes=np.zeros((3, 2))), ["axes[:, 0]", "non-zero"]),
    (dict(axes=np.eye(4)[:3, :].T), ["shape", "(3, n_w)"]),
    (dict(spin_inertia=-1.0), ["spin_inertia[0] = -1.0", "> 0"]),
    (dict(torque_limit=[0.1, 0.2]), ["torque_limit", "expected 1 or 3"]),
    (dict(momentum_limit=0.0), ["momentum_limit[0] = 0.0"]),
    (dict(viscous=np.nan), ["viscous[0] = nan", "finite"]),
    (dict(coulomb_speed=0.0), ["coulomb_speed", "> 0"]),
    (dict(allocation="bogus"), ["allocation = 'bogus'", "scale"]),
])
def test_cluster_errors(kw, words):
    args = dict(axes=np.eye(3))
    args.update(kw)
    with pytest.raises(SimulationError) as ei:
        WheelCluster(**args)
    for w in words:
        assert w in str(ei.value)


def test_preset_and_body_errors():
    with pytest.raises(SimulationError, match="cant = 60"):
        WheelCluster.pyramid(60.0)
    with pytest.raises(SimulationError, match="limit\\[1\\] = -1.0"):
        BodyTorque([1.0, -1.0, 1.0])
