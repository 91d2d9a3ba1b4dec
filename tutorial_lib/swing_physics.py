"""The swing seen as a pendulum (the chapter "The pymunk swing"): its period, energy and amplitude.

Pure functions of the swing's pymunk bodies (``SwingEnv.bodies``: the swing itself with the
rope, seat and thighs, the torso with the head, and the lower legs), kept outside
:class:`~tutorial_lib.swing_env.SwingEnv` so that the environment reads like Gymnasium's
CartPole. The environment uses two of them: :func:`compound_pendulum_period` for its natural
frequency, and :func:`com_amplitude_deg` for its default reward; the others are the checks
that the physics is right (the tests, the chapter's numbers).

Units are SI: metres, kilograms, seconds, radians (degrees where a name says ``_deg``).
"""

import math

import pymunk


def pendulum_constants(bodies):
    """The swing seen as one rigid body, with the robot frozen in its current posture.

    Args:
        bodies: the pymunk bodies of the swing (``SwingEnv.bodies``).

    Returns:
        ``(inertia, mass, distance)``: the moment of inertia of all bodies about the
        pivot (kg m^2, parallel-axis theorem on pymunk's moments), their total mass (kg),
        and the distance from the pivot to their centre of mass (m).
    """
    inertia, mass, com = 0.0, 0.0, pymunk.Vec2d(0, 0)
    for body in bodies:
        r = body.local_to_world(body.center_of_gravity)
        inertia += body.moment + body.mass * r.dot(r)
        mass += body.mass
        com += body.mass * r
    return inertia, mass, abs(com / mass)


def compound_pendulum_period(bodies, gravity):
    """Small-angle period of the swing with the robot frozen: ``2 pi sqrt(I / (M g d))``.

    Args:
        bodies: the pymunk bodies of the swing.
        gravity: in m/s^2.

    Returns:
        The period in seconds.
    """
    inertia, mass, d = pendulum_constants(bodies)
    return 2 * math.pi * math.sqrt(inertia / (mass * gravity * d))


def mechanical_energy(bodies, gravity, half_substep_s):
    """Kinetic plus potential energy of every body, in joules (0 height at the pivot).

    pymunk integrates with semi-implicit Euler, moving the bodies before it updates
    their velocities: after a step the velocities are half a physics substep ahead
    of the positions, so the potential energy is taken at the positions of that
    moment (``half_substep_s`` ahead). This time-centred sum is what the
    integrator keeps constant; mixing velocities and positions of different
    instants would show a spurious wobble of about ``omega * h`` of the swing's
    energy.

    Args:
        bodies: the pymunk bodies of the swing.
        gravity: in m/s^2.
        half_substep_s: half a physics substep, in seconds (``SwingEnv.dt_s / substeps / 2``).

    Returns:
        The total mechanical energy of the swing and robot.
    """
    energy = 0.0
    for body in bodies:
        v = body.velocity  # the velocity of the centre of gravity
        y = body.local_to_world(body.center_of_gravity).y + v.y * half_substep_s
        energy += 0.5 * body.mass * v.dot(v) + 0.5 * body.moment * body.angular_velocity**2
        energy += body.mass * gravity * y
    return energy


def equivalent_amplitude_deg(theta, theta_dot, omega_rad_s):
    """The amplitude a frozen, undamped swing would reach from this state, in degrees.

    Args:
        theta: angle from straight down, in radians.
        theta_dot: its rate, in radians per second.
        omega_rad_s: the swing's natural angular frequency.

    Returns:
        ``arccos(cos theta - theta_dot^2 / (2 omega^2))`` in degrees (180 if the swing has
        the energy to go over the top).
    """
    c = math.cos(theta) - theta_dot * theta_dot / (2 * omega_rad_s**2)
    return math.degrees(math.acos(max(-1.0, c)))


def com_amplitude_deg(parts, omega_rad_s):
    """The amplitude the swing's centre of mass would reach if the robot froze now.

    The angle of the centre of mass of all bodies seen from the pivot, and its
    rate, go through :func:`equivalent_amplitude_deg`. Unlike the rope's angle,
    the centre of mass does not jump when a limb moves (the rope is kicked
    back, the body forward), so this measure grows only when the swing really
    gains energy.

    Args:
        parts: ``(body, mass, centre_of_gravity)`` of each pymunk body of the swing (the
            environment reads a body's mass and centre of gravity once: they never change,
            and this runs at every step).
        omega_rad_s: the swing's natural angular frequency.

    Returns:
        The amplitude in degrees.
    """
    x = y = vx = vy = 0.0
    for body, mass, cog in parts:
        p, v = body.local_to_world(cog), body.velocity
        x += mass * p.x
        y += mass * p.y
        vx += mass * v.x
        vy += mass * v.y
    angle = math.atan2(x, -y)
    rate = (x * vy - y * vx) / (x * x + y * y)  # (r x v) / r^2, both times m^2
    return equivalent_amplitude_deg(angle, rate, omega_rad_s)
