"""Tests of tutorial_lib.swing_physics ("The pymunk swing"): period, energy and amplitude."""

import math

import numpy as np
import pymunk
import pytest

from tutorial_lib.swing_env import SwingEnv
from tutorial_lib.swing_physics import (
    com_amplitude_deg,
    compound_pendulum_period,
    equivalent_amplitude_deg,
    mechanical_energy,
    pendulum_constants,
)


def point_body(mass, moment, position, velocity=(0.0, 0.0), angular_velocity=0.0):
    """A lone pymunk body (not in a space) with its centre of gravity at ``position``."""
    body = pymunk.Body(mass, moment)
    body.position, body.velocity, body.angular_velocity = position, velocity, angular_velocity
    return body


def crossing_times(x, dt):
    """Times at which ``x`` changes sign, linearly interpolated between samples."""
    i = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    return (i + x[i] / (x[i] - x[i + 1])) * dt


# ----------------------------------------------------------------- by hand
def test_pendulum_constants_and_period_of_two_bodies_by_hand():
    """Parallel axes: I = sum(I_cm + m r^2); the period is 2 pi sqrt(I / (M g d))."""
    bodies = [point_body(2.0, 0.5, (0.0, -3.0)), point_body(1.0, 0.25, (0.0, -1.5))]
    inertia, mass, distance = pendulum_constants(bodies)
    assert inertia == pytest.approx(0.5 + 2 * 9 + 0.25 + 1 * 2.25)
    assert mass == 3.0
    assert distance == pytest.approx((2 * 3.0 + 1 * 1.5) / 3)
    period = compound_pendulum_period(bodies, gravity=9.81)
    assert period == pytest.approx(2 * math.pi * math.sqrt(inertia / (3.0 * 9.81 * distance)))
    # a light bob far from its own centre is the simple pendulum, 2 pi sqrt(L / g)
    bob = [point_body(1.0, 1e-9, (0.6, -0.8))]
    assert compound_pendulum_period(bob, 9.81) == pytest.approx(2 * math.pi * math.sqrt(1 / 9.81))


def test_mechanical_energy_of_one_body_by_hand():
    """Kinetic (moving and turning) plus potential, the height moved along v_y by the shift."""
    body = point_body(2.0, 0.5, (0.3, -1.5), velocity=(3.0, 0.4), angular_velocity=2.0)
    kinetic = 0.5 * 2.0 * (3.0**2 + 0.4**2) + 0.5 * 0.5 * 2.0**2
    assert mechanical_energy([body], 9.81, 0.0) == pytest.approx(kinetic + 2.0 * 9.81 * -1.5)
    shifted = kinetic + 2.0 * 9.81 * (-1.5 + 0.4 * 0.01)  # height y + v_y * half_substep_s
    assert mechanical_energy([body], 9.81, 0.01) == pytest.approx(shifted)


def test_equivalent_amplitude_of_a_pendulum_state():
    w = 2.3
    assert equivalent_amplitude_deg(math.radians(20), 0.0, w) == pytest.approx(20.0)
    assert equivalent_amplitude_deg(math.radians(-20), 0.0, w) == pytest.approx(20.0)
    # At the bottom with the speed of a 20-degree swing: sqrt(2 (1 - cos 20)) omega.
    speed = math.sqrt(2 * (1 - math.cos(math.radians(20)))) * w
    assert equivalent_amplitude_deg(0.0, speed, w) == pytest.approx(20.0)
    assert equivalent_amplitude_deg(0.0, -speed, w) == pytest.approx(20.0)
    assert equivalent_amplitude_deg(0.0, 10 * w, w) == 180.0  # over the top


def test_com_amplitude_is_the_equivalent_amplitude_of_the_centre_of_mass():
    """Two bodies: the angle of their common centre of mass and its rate, by hand."""
    angle, rate, omega = math.radians(25), 0.7, 2.2
    r1, r2 = 2.0, 1.0  # both on one line from the pivot, turning together at ``rate``

    def on_line(r, mass):
        p = (r * math.sin(angle), -r * math.cos(angle))
        v = (r * rate * math.cos(angle), r * rate * math.sin(angle))
        return point_body(mass, 1.0, p, velocity=v)

    bodies = [on_line(r1, 3.0), on_line(r2, 1.0)]
    parts = [(b, b.mass, b.center_of_gravity) for b in bodies]
    expected = equivalent_amplitude_deg(angle, rate, omega)
    assert com_amplitude_deg(parts, omega) == pytest.approx(expected)
    for body in bodies:
        body.velocity = (0.0, 0.0)
    assert com_amplitude_deg(parts, omega) == pytest.approx(25.0)  # at rest: its angle


# ----------------------------------------------------------------- the swing's bodies
def test_the_swing_is_a_compound_pendulum_of_its_bodies():
    env = SwingEnv()
    inertia, mass, distance = pendulum_constants(env.bodies)
    # ~2 m rope, a 4 kg robot on a 0.3 kg rope and a 0.5 kg seat
    assert mass == pytest.approx(0.3 + 0.5 + 4.0)
    assert 1.8 < distance < 2.1
    assert mass * distance**2 < inertia < mass * 2.3**2
    # the natural frequency the env uses is that of its bodies, robot upright
    period = compound_pendulum_period(env.bodies, env.gravity)
    assert 2 * math.pi / env.natural_frequency_rad_s == pytest.approx(period, rel=1e-12)


def test_small_angle_period_matches_the_compound_pendulum():
    env = SwingEnv(damping_half_life_s=None)
    env.reset(seed=0, options={"angle_deg": 3.0})
    predicted = compound_pendulum_period(env.bodies, env.gravity)
    theta = np.array([env.step(4)[0][0] for _ in range(900)], dtype=float)  # 30 s, ~11 periods
    crossings = crossing_times(theta - theta.mean(), env.dt_s)
    measured = 2 * np.mean(np.diff(crossings))
    assert len(crossings) >= 20
    assert measured == pytest.approx(predicted, rel=0.03)


def test_energy_is_conserved_without_damping_for_a_minute():
    """Energy and the equivalent amplitude hold for 60 s.

    pymunk moves the bodies, then updates their velocities: the velocities lead the positions by
    half a substep, and the energy is constant when heights are moved that far forward. Taken at
    mixed instants (no shift, or a shift backward) it wobbles several times more.
    """
    env = SwingEnv(damping_half_life_s=None)
    env.reset(seed=0, options={"angle_deg": 30.0})
    _, mass, distance = pendulum_constants(env.bodies)
    bottom = -mass * env.gravity * distance  # energy at rest, hanging straight
    half_substep = env.dt_s / env.substeps / 2

    def sample():
        return (
            mechanical_energy(env.bodies, env.gravity, half_substep),
            mechanical_energy(env.bodies, env.gravity, 0.0),
            mechanical_energy(env.bodies, env.gravity, -half_substep),
            env.swing_amplitude_deg(),
        )

    samples = [sample()]
    for _ in range(1800):
        env.step(4)
        samples.append(sample())
    centred, unshifted, backward, amplitude = np.array(samples).T
    swing_energy = centred[0] - bottom
    assert swing_energy > 5.0  # a 30 degree swing carries several joules
    assert np.ptp(centred) / swing_energy < 0.01
    assert np.ptp(backward) > np.ptp(unshifted) > 3 * np.ptp(centred)
    # the centre of mass hangs a little behind the rope: its amplitude is near 30 and stays
    assert amplitude[0] == pytest.approx(30.0, abs=1.5)
    assert np.ptp(amplitude) < 0.5
