"""The swing environment (the chapter "The pymunk swing"): a robot on a swing that must learn to pump.

A Gymnasium environment written as a sibling of Gymnasium's ``cartpole.py``:
one class, :class:`SwingEnv`, whose docstring is its manual, on pymunk's
public API. It is registered as ``"tutorial_lib/Swing-v0"`` when
:mod:`tutorial_lib` is imported; :func:`make_swing` makes it with the
registered time limit. The pendulum physics it relies on (period, energy,
amplitude) is in :mod:`tutorial_lib.swing_physics`; the controllers and episodes
in :mod:`tutorial_lib.swing_control`; the DQN on the swing in
:mod:`tutorial_lib.swing`, which also re-exports these names.

Why one file of about 580 lines: like ``cartpole.py``, the environment is one
class whose docstring is its manual (about 130 lines, in Gymnasium's sections);
split, a reader would have to open two files to read one environment.

Units are SI throughout: metres, kilograms, seconds, radians (degrees only
where a name says ``_deg``).
"""

import math
import operator

import gymnasium
import numpy as np
import pymunk
from gymnasium import spaces

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError
from tutorial_lib.swing_physics import com_amplitude_deg, compound_pendulum_period

REWARDS = ("amplitude_gain", "apex", "apex_theta2")
"""Names accepted by ``SwingEnv(reward=...)``; the first is the default."""

CONTROL_HZ = 30.0
"""Actions per simulated second of a :class:`SwingEnv` unless told otherwise (``control_hz``)."""

ACTION_MEANINGS = ("legs out", "legs in", "torso out", "torso in", "do nothing")
"""What each of the five discrete actions does (same order as the original code)."""

OBSERVATION_MEANINGS = (
    ("Rope angle", "rad", "0 hangs straight down, positive is forward (the way the robot faces)"),
    ("Rope angular velocity", "rad/s", "positive is swinging forward"),
    ("Torso angle", "rad", "relative to the seat; 0 upright, positive leans back"),
    ("Legs angle", "rad", "relative to the seat; 0 hanging down, positive is stretched forward"),
    ("Torso angular velocity", "rad/s", "relative to the seat"),
    ("Legs angular velocity", "rad/s", "relative to the seat"),
)
"""Name, unit and meaning of each number of the observation."""

# Fractions of the robot's mass in each part (a small seated humanoid).
_TORSO_FRACTION, _HEAD_FRACTION, _THIGHS_FRACTION, _SHINS_FRACTION = 0.40, 0.20, 0.15, 0.25


class SwingEnv(gymnasium.Env):
    """A robot on a swing that must learn to pump.

    **Description**

    A rigid rope hangs from a fixed pivot and carries a seat. A small humanoid
    robot sits on the seat: its thighs rest on the seat (they are part of the
    swinging body), its torso and head form one rigid body pivoted at the hip
    on the back of the seat, and its lower legs form another pivoted at the
    knee on the front of the seat. Each joint has rotary limits and a motor
    of bounded torque that drives the limb toward a target angle, so limbs
    take a few tenths of a second to move. The physics is simulated by pymunk
    in SI units (gravity 9.81 m/s^2); masses and moments of inertia are
    computed by pymunk from the shapes. The robot cannot push on anything but
    the seat: to swing higher it must move its body in time with the swing,
    as a child pumps a playground swing.

    The model follows the 2020 student project behind the book's guide (a
    rope, a seat, a torso and legs pivoted on the seat with rotary limits, a
    head, five discrete actions), rebuilt in metres and kilograms with
    computed moments, motors instead of one-step torque kicks, and passive
    damping that decays a free swing the way a real one does.

    **Action Space**

    ``Discrete(5)``. An action sets a motor's target; the limb then moves
    there at a bounded speed and torque while later actions are taken.

    ===  ==========  ======================================================
    Num  Action      Effect
    ===  ==========  ======================================================
    0    legs out    target the lower legs stretched forward (1.40 rad)
    1    legs in     target the lower legs tucked under the seat (-0.45 rad)
    2    torso out   target the torso leaning back (1.00 rad)
    3    torso in    target the torso leaning forward (-0.30 rad)
    4    do nothing  keep both targets
    ===  ==========  ======================================================

    The targets are scaled by ``pump_range``. At reset both targets are 0
    (torso upright, legs hanging).

    **Observation Space**

    A ``Box`` of six ``float32`` values, each clipped to its bounds (the
    physics stays inside them; the clip is a guarantee).

    ===  =============================  =====  =====
    Num  Observation                    Min    Max
    ===  =============================  =====  =====
    0    rope angle (rad)               -pi    pi
    1    rope angular velocity (rad/s)  -10    10
    2    torso angle (rad)              -0.45  1.15
    3    legs angle (rad)               -0.6   1.55
    4    torso angular velocity         -20    20
    5    legs angular velocity          -20    20
    ===  =============================  =====  =====

    The rope angle is 0 hanging straight down and positive forward (the way
    the robot faces), wrapped to [-pi, pi]. Limb angles and velocities are
    relative to the seat; positive is leaning back for the torso and
    stretching forward for the legs.

    **Rewards**

    ``reward="amplitude_gain"`` (default): the state of the swing's centre
    of mass (its angle ``Theta`` seen from the pivot and its rate) is turned
    into the amplitude it would reach if the robot froze and there were no
    damping, from the energy of a compound pendulum,
    ``A = arccos(cos Theta - Theta_dot^2 / (2 omega^2))``, with ``omega`` the
    natural angular frequency of the swing with the robot upright. The
    reward of a step is the gain of ``A`` in degrees. The rewards of an
    episode add up to the last ``A`` minus the first, so nothing can be
    earned by jiggling: only a swing that really grows pays. (The centre of
    mass is used rather than the rope because a limb's move kicks the rope.)

    ``reward="apex"``: the original group's reward. At an apex (the rope's
    angular velocity changes sign) and at the bottom (the angle changes sign)
    the reward is ``2 theta^2 + theta_dot^2`` in degrees and degrees per
    second; every action other than "do nothing" costs ``effort_penalty``.

    ``reward="apex_theta2"``: the group's first design, ``theta^2`` (degrees)
    at apexes only. It pays for many small apexes, which is how the group's
    first agent learnt fast tiny oscillations instead of a big swing.

    **Starting State**

    The rope starts at rest at an angle drawn uniformly from
    ``[-start_angle_deg, start_angle_deg]`` (default 5 degrees), the torso
    upright and the legs hanging, all at rest. ``reset(options={"angle_deg":
    a})`` starts at angle ``a`` instead.

    **Episode End**

    The swing cannot fail, so an episode never terminates. It is truncated
    by the time limit: ``gymnasium.make("tutorial_lib/Swing-v0")`` adds a
    1800-step limit, 60 s of simulated time at the default 30 Hz control.
    Made directly, ``SwingEnv()`` has no time limit (wrap it in
    ``gymnasium.wrappers.TimeLimit``).

    **Arguments**

    Example::

        import gymnasium
        import tutorial_lib

        env = gymnasium.make("tutorial_lib/Swing-v0", render_mode="rgb_array")

    - ``render_mode``: ``None``, ``"rgb_array"`` (frames as arrays, no display
      needed) or ``"human"`` (a pygame window).
    - ``reward``: one of ``"amplitude_gain"``, ``"apex"``, ``"apex_theta2"``.
    - ``rope_length_m``: pivot to seat, default 2.0.
    - ``robot_mass_kg``: default 4.0, split into torso (40%), head (20%),
      thighs (15%) and lower legs (25%).
    - ``gravity``: in m/s^2, default 9.81.
    - ``damping_half_life_s``: the time in which a free swing loses half its
      amplitude, default 60 s (about twenty back-and-forths); ``None``
      switches damping off.
    - ``max_torque_nm``: the motors' torque limit, default 15 N m.
    - ``limb_speed_rad_s``: the motors' top speed, default 4 rad/s.
    - ``pump_range``: fraction in (0, 1] of the target angles the actions use.
    - ``control_hz``: actions per simulated second, default 30.
    - ``substeps``: physics steps per action, default 4.
    - ``start_angle_deg``: the largest starting angle, in [0, 90].
    - ``effort_penalty``: the cost of a motor action under ``reward="apex"``.

    Every physical argument must be positive; a bad value raises
    ``ValueError`` naming it.

    **Version History**

    - v0: first version (this book, 2026).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    # Geometry of the seat and the robot (metres), in the swing body's frame:
    # the rope runs from the pivot (0, 0) down to the seat at (0, -rope_length).
    SEAT_SIZE = (0.30, 0.04)
    ROPE_MASS_KG = 0.3
    SEAT_MASS_KG = 0.5
    HIP_X, KNEE_X = -0.11, 0.11  # along the seat; the robot faces +x
    TORSO_SIZE = (0.10, 0.40)
    HEAD_RADIUS = 0.07
    SHIN_SIZE = (0.07, 0.35)
    # Joint limits and motor targets (radians, relative to the seat).
    TORSO_LIMITS = (-0.35, 1.05)
    LEGS_LIMITS = (-0.50, 1.45)
    TORSO_TARGETS = (-0.30, 1.00)  # (in, out)
    LEGS_TARGETS = (-0.45, 1.40)
    SERVO_GAIN = 10.0  # 1/s: the commanded limb speed per radian of error
    # Observation bounds (see the table in the docstring).
    THETA_DOT_MAX = 10.0
    LIMB_RATE_MAX = 20.0

    def __init__(
        self,
        render_mode=None,
        reward="amplitude_gain",
        rope_length_m=2.0,
        robot_mass_kg=4.0,
        gravity=9.81,
        damping_half_life_s=60.0,
        max_torque_nm=15.0,
        limb_speed_rad_s=4.0,
        pump_range=1.0,
        control_hz=CONTROL_HZ,
        substeps=4,
        start_angle_deg=5.0,
        effort_penalty=4.0,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ArgumentError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if reward not in REWARDS:
            raise ArgumentError(f"reward must be one of {REWARDS}, got {reward!r}")
        self.render_mode = render_mode
        self.reward_name = reward
        positive = dict(
            rope_length_m=rope_length_m, robot_mass_kg=robot_mass_kg, gravity=gravity,
            max_torque_nm=max_torque_nm, limb_speed_rad_s=limb_speed_rad_s,
            control_hz=control_hz,
        )  # fmt: skip
        for name, value in positive.items():
            setattr(self, name, check_range(name, value, 0, math.inf, low_open=True))
        if damping_half_life_s is not None:
            damping_half_life_s = check_range(
                "damping_half_life_s", damping_half_life_s, 0, math.inf, low_open=True
            )
        self.damping_half_life_s = damping_half_life_s
        self.pump_range = check_range("pump_range", pump_range, 0, 1, low_open=True)
        self.substeps = check_positive_int("substeps", substeps)
        self.start_angle_deg = check_range("start_angle_deg", start_angle_deg, 0, 90)
        self.effort_penalty = check_range("effort_penalty", effort_penalty, 0, math.inf)
        self.dt_s = 1.0 / self.control_hz
        self.metadata = {**self.metadata, "render_fps": self.control_hz}

        self.action_space = spaces.Discrete(len(ACTION_MEANINGS))
        (torso_low, torso_high), (legs_low, legs_high) = self.TORSO_LIMITS, self.LEGS_LIMITS
        w, rate = self.THETA_DOT_MAX, self.LIMB_RATE_MAX
        high = np.array([math.pi, w, torso_high + 0.1, legs_high + 0.1, rate, rate], np.float32)
        low = np.array([-math.pi, -w, torso_low - 0.1, legs_low - 0.1, -rate, -rate], np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high
        s = self.pump_range
        self._torso_in, self._torso_out = s * self.TORSO_TARGETS[0], s * self.TORSO_TARGETS[1]
        self._legs_in, self._legs_out = s * self.LEGS_TARGETS[0], s * self.LEGS_TARGETS[1]

        self._build_space(0.0)
        # The natural frequency of the swing with the robot upright, used by the
        # amplitude reward and by the pumping controller.
        period = compound_pendulum_period(self._bodies, self.gravity)
        self.natural_frequency_rad_s = 2 * math.pi / period
        self._screen = None
        self._clock = None

    # ----------------------------------------------------------------- physics
    def _build_space(self, theta):
        """Build a fresh pymunk world with the rope at angle ``theta`` and all at rest."""
        space = pymunk.Space()
        space.gravity = (0.0, -self.gravity)
        space.iterations = 10
        if self.damping_half_life_s is not None:
            # For theta'' = -c theta' - omega^2 theta the amplitude decays as
            # exp(-c t / 2); pymunk's damping is the velocity kept per second.
            c = 2 * math.log(2) / self.damping_half_life_s
            space.damping = math.exp(-c)
        m, L = self.robot_mass_kg, self.rope_length_m
        seat_w, seat_h = self.SEAT_SIZE
        top = -L + seat_h / 2  # the seat's upper surface

        # The swing body: rope, seat and the robot's thighs, rigid together.
        swing = pymunk.Body()
        rope = pymunk.Segment(swing, (0, 0), (0, -L), 0.01)
        rope.mass = self.ROPE_MASS_KG
        seat = pymunk.Poly(swing, _box(0, -L, seat_w, seat_h))
        seat.mass = self.SEAT_MASS_KG
        thighs = pymunk.Poly(swing, _box(0, top + 0.03, self.KNEE_X - self.HIP_X, 0.06))
        thighs.mass = _THIGHS_FRACTION * m
        # Torso and head, pivoted at the hip.
        torso = pymunk.Body()
        tw, th = self.TORSO_SIZE
        chest = pymunk.Poly(torso, _box(0, th / 2, tw, th))
        chest.mass = _TORSO_FRACTION * m
        head = pymunk.Circle(torso, self.HEAD_RADIUS, (0, th + self.HEAD_RADIUS))
        head.mass = _HEAD_FRACTION * m
        # Lower legs, pivoted at the knee.
        legs = pymunk.Body()
        lw, lh = self.SHIN_SIZE
        shins = pymunk.Poly(legs, _box(0, -lh / 2, lw, lh))
        shins.mass = _SHINS_FRACTION * m

        hip, knee = (self.HIP_X, top), (self.KNEE_X, top)
        swing.position, swing.angle = (0, 0), theta
        torso.position, torso.angle = pymunk.Vec2d(*hip).rotated(theta), theta
        legs.position, legs.angle = pymunk.Vec2d(*knee).rotated(theta), theta

        torso_motor = pymunk.SimpleMotor(swing, torso, 0.0)
        legs_motor = pymunk.SimpleMotor(swing, legs, 0.0)
        torso_motor.max_force = legs_motor.max_force = self.max_torque_nm
        pivots = [
            pymunk.PivotJoint(space.static_body, swing, (0, 0), (0, 0)),
            pymunk.PivotJoint(swing, torso, hip, (0, 0)),
            pymunk.PivotJoint(swing, legs, knee, (0, 0)),
        ]
        # A pivot moving on a circle drifts outward a little every substep and
        # pymunk pushes it back; its default (gentle) correction drains about
        # 7% of the swing's energy a minute. Correcting 30% of the error per
        # substep keeps the drain below 0.5% (see the tests).
        substeps_per_s = self.substeps * self.control_hz
        for pivot in pivots:
            pivot.error_bias = (1 - 0.3) ** substeps_per_s
        joints = [
            *pivots,
            pymunk.RotaryLimitJoint(swing, torso, *self.TORSO_LIMITS),
            pymunk.RotaryLimitJoint(swing, legs, *self.LEGS_LIMITS),
            torso_motor,
            legs_motor,
        ]
        # One shape group: the parts overlap at the joints and never collide
        # (as in the original), which also keeps pymunk's step cheap.
        shapes = (rope, seat, thighs, chest, head, shins)
        for shape in shapes:
            shape.filter = pymunk.ShapeFilter(group=1)
        space.add(swing, torso, legs, *shapes, *joints)
        self._space = space
        self._swing, self._torso, self._legs = swing, torso, legs
        self._torso_motor, self._legs_motor = torso_motor, legs_motor
        self._bodies = (swing, torso, legs)
        # Each body's mass and centre of gravity (in its own frame) never change: read
        # them once for swing_amplitude_deg, called every step.
        self._com_parts = [(b, b.mass, b.center_of_gravity) for b in self._bodies]

    @property
    def bodies(self):
        """The three pymunk bodies: the swing (rope, seat, thighs), the torso, the lower legs.

        :mod:`tutorial_lib.swing_physics` reads the swing's period, energy and amplitude
        from them.
        """
        return self._bodies

    def swing_amplitude_deg(self):
        """The amplitude the swing's centre of mass would reach if the robot froze now.

        The default reward is its gain over a step; see
        :func:`tutorial_lib.swing_physics.com_amplitude_deg`.

        Returns:
            The amplitude in degrees.
        """
        return com_amplitude_deg(self._com_parts, self.natural_frequency_rad_s)

    # ------------------------------------------------------------- gym API
    def reset(self, *, seed=None, options=None):
        """Start a new episode: the rope at rest at a small random angle, the robot upright.

        Args:
            seed: seeds the environment's random generator (same seed, same episode).
            options: ``{"angle_deg": a}`` starts at angle ``a`` (in [-90, 90])
                instead of a random one.

        Returns:
            The first observation and an empty info dict.

        Raises:
            ValueError: if ``options["angle_deg"]`` is outside [-90, 90].
        """
        super().reset(seed=seed)
        limit = math.radians(self.start_angle_deg)
        theta = float(self.np_random.uniform(-limit, limit))
        if options and "angle_deg" in options:
            theta = math.radians(check_range("angle_deg", options["angle_deg"], -90, 90))
        self._build_space(theta)
        self._torso_target = 0.0
        self._legs_target = 0.0
        self._steps = 0
        obs = self._observation()
        self._theta, self._theta_dot = float(obs[0]), float(obs[1])
        self._amplitude = self.swing_amplitude_deg()
        if self.render_mode == "human":
            self.render()
        return obs, {}

    def step(self, action):
        """Apply one action for ``1 / control_hz`` seconds of simulated time.

        Args:
            action: an integer in ``[0, 4]`` (see the Action Space table).

        Returns:
            ``(observation, reward, terminated, truncated, info)``; ``terminated``
            and ``truncated`` are always False (the time limit is a wrapper).

        Raises:
            ValueError: if ``action`` is not an integer in ``[0, 4]``.
        """
        try:
            a = operator.index(action)
        except TypeError:
            a = -1
        if not 0 <= a <= 4:
            raise ArgumentError(f"action must be an integer in [0, 4], got {action!r}")
        if a == 0:
            self._legs_target = self._legs_out
        elif a == 1:
            self._legs_target = self._legs_in
        elif a == 2:
            self._torso_target = self._torso_out
        elif a == 3:
            self._torso_target = self._torso_in

        # Servo motors: a limb speed proportional to the angle error, capped at
        # the top speed; the torque cap (max_force) makes heavy moves slower.
        # pymunk's SimpleMotor drives (b.angular_velocity - a.angular_velocity) to -rate.
        # The limb angles are those of the last observation (the state now).
        speed, gain = self.limb_speed_rad_s, self.SERVO_GAIN
        err = self._torso_target - self._torso_angle
        self._torso_motor.rate = -max(-speed, min(speed, gain * err))
        err = self._legs_target - self._legs_angle
        self._legs_motor.rate = -max(-speed, min(speed, gain * err))
        h = self.dt_s / self.substeps
        for _ in range(self.substeps):
            self._space.step(h)
        self._steps += 1

        obs = self._observation()
        theta, theta_dot = float(obs[0]), float(obs[1])
        reward = self._reward(a, theta, theta_dot)
        self._theta, self._theta_dot = theta, theta_dot
        if self.render_mode == "human":
            self.render()
        return obs, reward, False, False, {}

    def _observation(self):
        swing, torso, legs = self._bodies
        angle, w = swing.angle, swing.angular_velocity
        self._torso_angle = torso.angle - angle
        self._legs_angle = legs.angle - angle
        obs = np.array(
            [
                math.remainder(angle, 2 * math.pi),
                w,
                self._torso_angle,
                self._legs_angle,
                torso.angular_velocity - w,
                legs.angular_velocity - w,
            ],
            dtype=np.float32,
        )
        # Clipping keeps the declared bounds a promise, whatever the physics does
        # (two ufunc calls: np.clip costs several times more per step).
        np.maximum(obs, self._obs_low, out=obs)
        return np.minimum(obs, self._obs_high, out=obs)

    def _reward(self, action, theta, theta_dot):
        if self.reward_name == "amplitude_gain":
            amplitude = self.swing_amplitude_deg()
            reward = amplitude - self._amplitude
            self._amplitude = amplitude
            return reward
        apex = (theta_dot > 0) != (self._theta_dot > 0)
        if self.reward_name == "apex_theta2":
            return math.degrees(theta) ** 2 if apex else 0.0
        bottom = (theta > 0) != (self._theta > 0)
        reward = -self.effort_penalty if action != 4 else 0.0
        if apex or bottom:
            reward += 2 * math.degrees(theta) ** 2 + math.degrees(theta_dot) ** 2
        return reward

    # ------------------------------------------------------------ rendering
    def render(self):
        """Draw the swing and the robot.

        Returns:
            A ``(300, 480, 3)`` uint8 frame for ``render_mode="rgb_array"``;
            ``None`` otherwise (``"human"`` draws in a window).
        """
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; nothing drawn")
            return None
        frame = self._draw()
        if self.render_mode == "rgb_array":
            return frame
        import pygame

        if self._screen is None:
            pygame.init()
            pygame.display.init()
            self._screen = pygame.display.set_mode(frame.shape[1::-1])
            self._clock = pygame.time.Clock()
        surface = pygame.surfarray.make_surface(frame.swapaxes(0, 1))
        self._screen.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])
        return None

    def _draw(self, width=480, height=300):
        from PIL import Image, ImageDraw

        reach = self.rope_length_m + 0.7
        # Pixels per metre: the whole swing fits sideways and below the pivot.
        scale = min(width / (2 * reach), (height - 35) / (self.rope_length_m + 0.4))
        ox, oy = width / 2, 25

        def px(p):
            return (ox + scale * p[0], oy - scale * p[1])

        image = Image.new("RGB", (width, height), (245, 245, 240))
        draw = ImageDraw.Draw(image)
        draw.line([(0, height - 4), (width, height - 4)], fill=(120, 160, 90), width=8)
        colours = {
            self._swing: (110, 80, 50),
            self._torso: (60, 110, 200),
            self._legs: (40, 80, 160),
        }
        for shape in self._space.shapes:
            body = shape.body
            colour = colours[body]
            if isinstance(shape, pymunk.Segment):
                a, b = body.local_to_world(shape.a), body.local_to_world(shape.b)
                draw.line([px(a), px(b)], fill=(90, 90, 90), width=2)
            elif isinstance(shape, pymunk.Circle):
                c = px(body.local_to_world(shape.offset))
                r = shape.radius * scale
                draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=(230, 180, 60))
            else:
                points = [px(body.local_to_world(v)) for v in shape.get_vertices()]
                draw.polygon(points, fill=colour)
        draw.ellipse([ox - 4, oy - 4, ox + 4, oy + 4], fill=(0, 0, 0))
        theta = math.degrees(math.remainder(self._swing.angle, 2 * math.pi))
        draw.text((8, 8), f"t = {self._steps * self.dt_s:5.1f} s", fill=(0, 0, 0))
        draw.text((8, 22), f"angle = {theta:+6.1f} deg", fill=(0, 0, 0))
        return np.asarray(image, dtype=np.uint8)

    def close(self):
        """Close the pygame window if one was opened."""
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._screen = None


def _box(cx, cy, w, h):
    """Vertices of a ``w`` by ``h`` rectangle centred on ``(cx, cy)``."""
    return [
        (cx - w / 2, cy - h / 2),
        (cx + w / 2, cy - h / 2),
        (cx + w / 2, cy + h / 2),
        (cx - w / 2, cy + h / 2),
    ]


def make_swing(seed=None, render_mode=None, **kwargs):
    """Make the registered swing (with its 60 s time limit), optionally seeding the action space.

    Args:
        seed: if given, seeds ``action_space.sample()``; episodes are seeded by ``reset``.
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        **kwargs: any argument of :class:`SwingEnv` (``reward=``, ``pump_range=``, ...).

    Returns:
        The environment made by ``gymnasium.make("tutorial_lib/Swing-v0", ...)``.
    """
    import tutorial_lib

    env = gymnasium.make(tutorial_lib.SWING_ENV_ID, render_mode=render_mode, **kwargs)
    if seed is not None:
        env.action_space.seed(seed)
    return env
