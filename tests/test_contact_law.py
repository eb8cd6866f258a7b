"""The paper's contact law (biobiped_model.laws.contact_point, documented in biobiped_model.contact)
against closed forms written here, independently of the compiled code.

The parameters are chosen so that every regime is told apart: mu_fs != mu_fk (a law that swapped
them fails), and forces well away from the thresholds except where a threshold is the point.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from biobiped_model.laws import contact_point

K_C, LAMBDA, K_FS, D_FS, MU_S, MU_K, V_STIC = 2.0e5, 1.0e6, 4.0e4, 50.0, 0.8, 0.5, 0.01
PARAMS = np.array([K_C, LAMBDA, K_FS, D_FS, MU_S, MU_K, V_STIC])


def law(x, z, x_dot, z_dot, anchor=0.0, sticking=True, in_contact=True, slip=0.0):
    """(F_t, F_n, anchor, sticking, in_contact, slip velocity) after one evaluation."""
    return contact_point(PARAMS, x, z, x_dot, z_dot, anchor, sticking, in_contact, slip)


def normal(depth, depth_rate):
    return max(0.0, K_C * depth + LAMBDA * depth * depth_rate)


def test_above_the_ground_no_force_and_no_contact():
    ft, fn, anchor, sticking, in_contact, slip = law(0.3, 1e-4, 1.0, -1.0, anchor=0.2, sticking=False, slip=0.4)
    assert (ft, fn, in_contact, slip) == (0.0, 0.0, False, 0.0)
    assert anchor == 0.2 and sticking is False          # the stick state is kept, unused


@pytest.mark.parametrize("depth, rate", [(1e-3, 0.0), (2e-3, 0.1), (2e-3, -0.05)])
def test_normal_force_is_spring_plus_depth_weighted_damping(depth, rate):
    ft, fn, *_ = law(0.0, -depth, 0.0, -rate, anchor=0.0)
    assert fn == pytest.approx(K_C * depth + LAMBDA * depth * rate, rel=1e-12)


def test_normal_force_never_pulls():
    depth, rate = 1e-3, -0.5                             # leaving fast: k d + lambda d d_dot < 0
    assert K_C * depth + LAMBDA * depth * rate < 0
    _, fn, *_ = law(0.0, -depth, 0.0, -rate)
    assert fn == 0.0


def test_touch_down_anchors_where_the_point_lands_and_sticks():
    x, x_dot = 0.123, 0.002
    ft, fn, anchor, sticking, in_contact, slip = law(x, -1e-3, x_dot, -0.01, anchor=-5.0, sticking=False,
                                                     in_contact=False, slip=0.3)
    assert anchor == x and sticking and in_contact and slip == 0.0
    assert ft == pytest.approx(-D_FS * x_dot, rel=1e-12)   # no displacement from the new anchor yet


def test_sticking_point_is_a_spring_damper_to_its_anchor():
    depth = 1e-3
    fn = normal(depth, 0.0)
    delta, x_dot = 1e-4, 1e-3                             # |F_t| = 4 + 0.05 N, well below mu_fs F_n = 160 N
    ft, _, anchor, sticking, _, slip = law(0.5 + delta, -depth, x_dot, 0.0, anchor=0.5)
    assert ft == pytest.approx(-K_FS * delta - D_FS * x_dot, rel=1e-12)
    assert abs(ft) < MU_S * fn and sticking and anchor == 0.5 and slip == 0.0


def test_it_starts_to_slip_above_mu_fs_not_mu_fk():
    depth = 1e-3
    fn = normal(depth, 0.0)                               # 200 N: mu_fk F_n = 100 N, mu_fs F_n = 160 N
    between = 130.0 / K_FS                                # a stick force between the two
    ft, _, _, sticking, _, _ = law(between, -depth, 0.0, 0.0, anchor=0.0)
    assert sticking and ft == pytest.approx(-130.0, rel=1e-12), "below mu_fs F_n it must still stick"
    beyond = 170.0 / K_FS
    x_dot = 0.05
    ft, _, anchor, sticking, in_contact, slip = law(beyond, -depth, x_dot, 0.0, anchor=0.0)
    assert not sticking and in_contact and slip == x_dot and anchor == 0.0
    assert ft == pytest.approx(-MU_K * fn * math.copysign(1.0, x_dot), rel=1e-12), "slip force is mu_fk F_n"


@pytest.mark.parametrize("x_dot", [0.2, -0.2])
def test_slipping_is_kinetic_friction_against_the_motion(x_dot):
    depth = 2e-3
    fn = normal(depth, 0.0)
    ft, got_fn, anchor, sticking, _, slip = law(1.0, -depth, x_dot, 0.0, anchor=0.0, sticking=False, slip=x_dot)
    assert got_fn == pytest.approx(fn) and not sticking and slip == x_dot and anchor == 0.0
    assert ft == pytest.approx(-MU_K * fn * np.sign(x_dot), rel=1e-12)


def test_a_slipping_point_that_slows_below_v_stic_sticks_again_where_it_is():
    depth = 2e-3
    x, x_dot = 0.7, 0.5 * V_STIC
    ft, _, anchor, sticking, _, slip = law(x, -depth, x_dot, 0.0, anchor=0.0, sticking=False, slip=0.1)
    assert sticking and anchor == x and slip == 0.0
    assert ft == pytest.approx(-D_FS * x_dot, rel=1e-12)


def test_a_slipping_point_that_reverses_sticks_again_even_when_fast():
    depth = 2e-3
    x, x_dot = 0.7, -0.3                                  # was slipping at +0.1 m/s: it passed through zero
    ft, _, anchor, sticking, _, _ = law(x, -depth, x_dot, 0.0, anchor=0.0, sticking=False, slip=0.1)
    fn = normal(depth, 0.0)
    assert anchor == x
    stick_force = -D_FS * x_dot                           # 15 N < mu_fs F_n: it holds
    assert sticking and ft == pytest.approx(stick_force, rel=1e-12) and abs(stick_force) < MU_S * fn


def test_slip_without_velocity_opposes_the_spring_force():
    depth = 1e-3
    fn = normal(depth, 0.0)
    ft, _, _, sticking, _, slip = law(200.0 / K_FS, -depth, 0.0, 0.0, anchor=0.0)   # spring force -200 N
    assert not sticking and slip == 0.0
    assert ft == pytest.approx(-MU_K * fn, rel=1e-12)     # direction -sign(-200 N) ... times -1: against +x


def test_the_law_is_an_odd_function_of_the_tangential_motion():
    depth = 1.5e-3
    for args in [(3e-4, 2e-3, True), (8e-3, 0.3, True), (0.2, 0.4, False)]:
        delta, x_dot, sticking = args
        plus = law(delta, -depth, x_dot, 0.0, anchor=0.0, sticking=sticking, slip=x_dot if not sticking else 0.0)
        minus = law(-delta, -depth, -x_dot, 0.0, anchor=0.0, sticking=sticking, slip=-x_dot if not sticking else 0.0)
        assert plus[0] == pytest.approx(-minus[0], rel=1e-12) and plus[1] == minus[1] and plus[3] == minus[3]
