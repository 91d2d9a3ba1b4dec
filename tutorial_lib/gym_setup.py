"""Gymnasium setup (the book's first chapter, "Gymnasium setup").

Making a seeded CartPole, running an episode with any policy, the random,
heuristic and lookahead policies, the book's one evaluator and solved rule
(:func:`evaluate_policy`, :func:`solved_at`), the observation and action spaces
as tables, and turning rendered frames into an animation (HTML for notebooks and
the built book, GIF for files). Later chapters reuse :func:`run_episode`,
:func:`evaluate_policy`, :func:`solved_at`, :func:`frames_to_html` and
:func:`save_gif`; the lab's episode player is
:class:`tutorial_lib.exercises.gym_setup.EpisodePlayer`.
"""

import os
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from tutorial_lib._stats import running_mean
from tutorial_lib._validate import check_positive_int
from tutorial_lib.errors import ArgumentError

CARTPOLE_VERSIONS = ("v0", "v1")

# What each number of CartPole's observation and action means (the bounds come
# from the live environment, never from this list).
OBSERVATION_MEANINGS = (
    ("Cart position", "m", "distance of the cart from the centre of the track"),
    ("Cart velocity", "m/s", "positive means moving right"),
    ("Pole angle", "rad", "0 is upright, positive leans right"),
    ("Pole angular velocity", "rad/s", "how fast the pole is falling (not a tip speed)"),
)
ACTION_MEANINGS = ("Push the cart to the left", "Push the cart to the right")

Policy = Callable[[np.ndarray], int]


def make_cartpole(version="v1", seed=None, render_mode=None):
    """Make a CartPole environment of either version, optionally seeded.

    Args:
        version: ``"v0"`` (200-step episodes, solved at 195) or ``"v1"``
            (500-step episodes, solved at 475).
        seed: if given, seeds the action space so that ``action_space.sample()``
            is reproducible. Episodes are seeded by ``env.reset(seed=...)``.
        render_mode: ``None``, ``"rgb_array"`` (frames as arrays, works on a
            machine without a screen) or ``"human"`` (a window).

    Returns:
        The environment, wrapped by Gymnasium's time limit.

    Raises:
        ValueError: if ``version`` is not ``"v0"`` or ``"v1"``.
    """
    if version not in CARTPOLE_VERSIONS:
        raise ArgumentError(f"version must be one of {CARTPOLE_VERSIONS}, got {version!r}")
    if render_mode == "rgb_array":
        use_headless_rendering()
    with warnings.catch_warnings():
        # v0 is deprecated upstream; the book uses it on purpose to match the guide.
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(f"CartPole-{version}", render_mode=render_mode)
    if seed is not None:
        env.action_space.seed(seed)
    return env


def use_headless_rendering():
    """Let pygame draw frames off-screen (no display needed, no warnings printed).

    Sets ``SDL_VIDEODRIVER=dummy`` unless the user already chose a driver.
    """
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


@dataclass
class EpisodeResult:
    """What one episode produced.

    Attributes:
        total_reward: sum of the rewards (for CartPole, the number of steps the
            pole stayed up).
        length: number of steps taken.
        terminated: True if the episode ended because the task failed or
            succeeded (the pole fell, the cart left the track).
        truncated: True if it ended because of the time limit.
        frames: rendered frames (``(H, W, 3)`` uint8 arrays) if recorded, else empty.
    """

    total_reward: float
    length: int
    terminated: bool
    truncated: bool
    frames: list = field(default_factory=list)


def run_episode(env, policy, seed=None, record_frames=False, max_steps=None):
    """Run one episode of ``env`` with ``policy`` and return what happened.

    Args:
        env: a Gymnasium environment (made with ``render_mode="rgb_array"`` if
            ``record_frames`` is True).
        policy: a function from an observation to an action of ``env.action_space`` (one
            with a ``check_fits(env)`` method is asked first, :func:`check_policy_fits`).
        seed: the seed of ``env.reset``; the same seed gives the same episode.
        record_frames: keep every rendered frame, first state included.
        max_steps: stop after this many steps even if the environment has not
            ended the episode (``None``: run until it does).

    Returns:
        An :class:`EpisodeResult`.

    Raises:
        ValueError: if ``policy`` returns an action outside the action space, or
            ``record_frames`` is asked of an environment that does not render arrays.
    """
    if record_frames and env.render_mode != "rgb_array":
        raise ArgumentError(
            "record_frames=True needs an env made with render_mode='rgb_array', "
            f"got render_mode={env.render_mode!r}"
        )
    check_policy_fits(policy, env)
    obs, _ = env.reset(seed=seed)
    frames = [env.render()] if record_frames else []
    total_reward, length = 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        if max_steps is not None and length >= max_steps:
            break
        action = policy(obs)
        if not env.action_space.contains(action):
            raise ArgumentError(
                f"policy returned {action!r}, which is not in the action space "
                f"{env.action_space}; allowed actions are 0 .. {env.action_space.n - 1}"
                if isinstance(env.action_space, gym.spaces.Discrete)
                else f"policy returned {action!r}, which is not in {env.action_space}"
            )
        obs, reward, terminated, truncated, _ = env.step(action)
        total_reward += float(reward)
        length += 1
        if record_frames:
            frames.append(env.render())
    return EpisodeResult(total_reward, length, bool(terminated), bool(truncated), frames)


def env_name(env):
    """What to call ``env`` in a message: its Gymnasium id, or its class's name if it has no
    spec (an env made by hand rather than with ``gymnasium.make``)."""
    return env.spec.id if env.spec is not None else type(env.unwrapped).__name__


def check_policy_fits(policy, env):
    """Before the first step: a policy that can tell whether it fits ``env`` is asked.

    A policy made from a trained agent (a network's, a Q-table's) has a method
    ``check_fits(env)`` that raises ``ArgumentError`` naming both shapes when the agent does
    not take ``env``'s observations or actions; every evaluator of the book calls this first,
    so a misfit stops with that message instead of deep inside the agent.
    """
    check = getattr(policy, "check_fits", None)
    if callable(check):
        check(env)


def random_policy(action_space, seed=None):
    """A policy that ignores the observation and picks a uniformly random action.

    Args:
        action_space: a ``gymnasium.spaces.Discrete`` space.
        seed: seed of the policy's own random generator.

    Returns:
        A function ``policy(obs) -> int``.
    """
    if not isinstance(action_space, gym.spaces.Discrete):
        raise ArgumentError(f"action_space must be a Discrete space, got {action_space}")
    rng = np.random.default_rng(seed)
    n, start = int(action_space.n), int(action_space.start)

    def policy(obs):
        return start + int(rng.integers(n))

    return policy


def heuristic_policy(obs):
    """Push the cart toward the side the pole leans: right (1) if the angle is positive.

    Args:
        obs: a CartPole observation ``[x, x_dot, theta, theta_dot]``.

    Returns:
        The action, 0 (push left) or 1 (push right).
    """
    obs = np.asarray(obs)
    if obs.shape != (4,):
        raise ArgumentError(f"obs must be a CartPole observation of shape (4,), got {obs.shape}")
    return int(obs[2] > 0)


def lookahead_policy(obs):
    """Push toward where the pole will be: right (1) if the angle plus half its rate is positive.

    The solution of the chapter's exercise: the heuristic looks at the angle only, this policy
    also at where the angle is going.

    Args:
        obs: a CartPole observation ``[x, x_dot, theta, theta_dot]``.

    Returns:
        The action, 0 (push left) or 1 (push right).
    """
    obs = np.asarray(obs)
    if obs.shape != (4,):
        raise ArgumentError(f"obs must be a CartPole observation of shape (4,), got {obs.shape}")
    return int(obs[2] + 0.5 * obs[3] > 0)


def evaluate_policy(policy, env, episodes=100, seed=0):
    """The total reward of ``episodes`` episodes of ``policy``: the book's one seeding rule.

    Episode ``i`` starts from ``env.reset(seed=seed + i)``, so an evaluation of 100 episodes
    from seed 0 plays the same 100 episodes whatever the policy, and two evaluations from
    seeds far apart share none. Every evaluator of the library (the Q-table's, the DQN's, the
    swing's) plays its episodes by this rule.

    Args:
        policy: a function from an observation to an action.
        env: the environment to run it in.
        episodes: how many episodes (at least 1).
        seed: seed of the first episode, an integer ``>= 0``.

    Returns:
        A numpy array of the episodes' total rewards.
    """
    episodes = check_positive_int("episodes", episodes)
    seed = check_positive_int("seed", seed, minimum=0)
    return np.array([run_episode(env, policy, seed=seed + i).total_reward for i in range(episodes)])


#: Episodes in the mean that decides "solved": Gymnasium's CartPole is solved when the mean
#: return of 100 consecutive episodes reaches its ``reward_threshold``.
SOLVED_WINDOW = 100


def solved_at(returns, threshold, window=SOLVED_WINDOW):
    """When a run was first solved: the book's one solved rule.

    A run is solved after episode ``n`` when the mean return of episodes ``n - window + 1 ..
    n`` reaches ``threshold``. Called on the last ``window`` returns only, it answers whether
    the run is solved now (``solved_at(returns[-window:], ...) == window``).

    Args:
        returns: 1-D sequence of episode returns, in order.
        threshold: the reward threshold (CartPole-v1: 475, v0: 195).
        window: number of consecutive episodes averaged, ``>= 1``.

    Returns:
        The 1-based episode count ``n`` of the first full window that reaches ``threshold``;
        ``None`` if none does (or there are fewer than ``window`` returns).
    """
    window = check_positive_int("window", window)
    returns = np.asarray(returns, dtype=float)
    if returns.ndim != 1:
        raise ArgumentError(f"returns must be a 1-D sequence, got shape {returns.shape}")
    means = running_mean(returns, window)[window - 1 :]  # full windows only
    hits = np.flatnonzero(means >= threshold)
    return int(hits[0]) + window if hits.size else None


@dataclass
class Table:
    """A small table that displays itself as HTML in notebooks and the built book.

    Attributes:
        headers: the column names.
        rows: one tuple per row.
    """

    headers: tuple
    rows: list

    def _repr_html_(self):
        cell = 'style="padding: 0.25em 0.9em; text-align: left"'
        head = "".join(f"<th {cell}>{h}</th>" for h in self.headers)
        body = "".join(
            "<tr>" + "".join(f"<td {cell}>{_fmt(v)}</td>" for v in row) + "</tr>"
            for row in self.rows
        )
        return (
            '<table class="table" style="border-collapse: collapse">'
            f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
        )

    def to_markdown(self):
        """The table as Markdown text."""
        lines = ["| " + " | ".join(self.headers) + " |", "|" + "---|" * len(self.headers)]
        lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in self.rows]
        return "\n".join(lines)


def _fmt(value):
    if isinstance(value, float | np.floating):
        if not np.isfinite(value):
            return "-inf" if value < 0 else "inf"
        if abs(value) > 1e30:
            return f"{value:.2e}"
        return f"{value:.4g}"
    return str(value)


def observation_table(env):
    """CartPole's observation space as a table, bounds read from ``env``.

    Args:
        env: a CartPole environment (either version).

    Returns:
        A :class:`Table` with one row per observation number: index, name,
        unit, low and high bound (from ``env.observation_space``), meaning.
    """
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or space.shape != (len(OBSERVATION_MEANINGS),):
        raise ArgumentError(f"env must be a CartPole with a Box(4) observation, got {space}")
    rows = [
        (i, name, unit, float(space.low[i]), float(space.high[i]), meaning)
        for i, (name, unit, meaning) in enumerate(OBSERVATION_MEANINGS)
    ]
    return Table(("index", "observation", "unit", "low", "high", "meaning"), rows)


def action_table(env):
    """CartPole's action space as a table read from ``env``.

    Args:
        env: a CartPole environment (either version).

    Returns:
        A :class:`Table` with one row per action: its number and meaning.
    """
    space = env.action_space
    if not isinstance(space, gym.spaces.Discrete) or space.n != len(ACTION_MEANINGS):
        raise ArgumentError(f"env must be a CartPole with a Discrete(2) action space, got {space}")
    rows = [(int(space.start) + i, m) for i, m in enumerate(ACTION_MEANINGS)]
    return Table(("action", "meaning"), rows)


def termination_limits(env):
    """The angle (degrees) and cart position (metres) past which CartPole terminates.

    Args:
        env: a CartPole environment.

    Returns:
        A dict with ``angle_deg``, ``angle_rad`` and ``x`` read from the environment's
        own constants, plus ``max_episode_steps`` and ``reward_threshold`` from its spec.
    """
    cartpole = env.unwrapped
    return {
        "angle_rad": float(cartpole.theta_threshold_radians),
        "angle_deg": float(np.degrees(cartpole.theta_threshold_radians)),
        "x": float(cartpole.x_threshold),
        "max_episode_steps": env.spec.max_episode_steps,
        "reward_threshold": env.spec.reward_threshold,
    }


def _check_frames(frames):
    frames = list(frames) if frames is not None else []
    if not frames:
        raise ArgumentError("frames must contain at least one frame, got an empty list")
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        raise ArgumentError(
            f"frames must be (height, width, 3) uint8 arrays, got shape {first.shape} "
            f"and dtype {first.dtype}"
        )
    return frames


# Dots per inch of the animation's figure: it is sized in inches so that its pixels are the
# frames' pixels times ``scale``.
_DPI = 100


def even_frames(frames, max_frames):
    """At most ``max_frames`` of ``frames``, evenly spaced, the first (and last) included.

    Args:
        frames: a list of frames.
        max_frames: the most frames to keep, an integer ``>= 1``.

    Returns:
        ``frames`` itself when it is short enough, else a new list.
    """
    check_positive_int("max_frames", max_frames)
    if len(frames) <= max_frames:
        return frames
    keep = np.linspace(0, len(frames) - 1, max_frames).round().astype(int)
    return [frames[i] for i in keep]


def frames_to_html(frames, fps=30, scale=0.5, max_frames=300):
    """Turn rendered frames into an HTML animation with play/pause/step buttons and a slider.

    Uses matplotlib's JavaScript player (``Animation.to_jshtml``): the frames are embedded
    in the page as base64 PNG images, so the animation plays in a notebook and in the built
    book without a running kernel. It starts paused and loops once played.

    Args:
        frames: a non-empty list of ``(H, W, 3)`` uint8 frames.
        fps: frames per second of playback.
        scale: size of the displayed frames relative to the originals, in
            (0, 1] (smaller pages load faster).
        max_frames: keep at most this many frames (evenly spaced) so a long
            episode does not make a huge page.

    Returns:
        An ``IPython.display.HTML`` object (the player inside ``<div class="tl-animation">``);
        display it (or make it a cell's last expression) to show the animation.
    """
    import matplotlib
    from IPython.display import HTML
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    frames = _check_frames(frames)
    if fps <= 0:
        raise ArgumentError(f"fps must be > 0, got {fps!r}")
    if not 0 < scale <= 1:
        raise ArgumentError(f"scale must be in (0, 1], got {scale!r}")
    frames = even_frames(frames, max_frames)
    height, width = np.asarray(frames[0]).shape[:2]
    # A Figure made without pyplot: no GUI backend is involved (it renders with Agg, also on a
    # machine without a screen) and a notebook never shows it as an extra static image.
    fig = Figure(figsize=(width * scale / _DPI, height * scale / _DPI), dpi=_DPI)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_axis_off()
    image = ax.imshow(np.asarray(frames[0]))

    def show(i):
        image.set_data(np.asarray(frames[i]))
        return (image,)

    anim = FuncAnimation(fig, show, frames=len(frames), interval=1000 / fps)
    # Locally: PNG frames at the figure's dpi, and room for every frame (matplotlib otherwise
    # drops the frames past 20 MB). A frame's PNG is at most about its RGBA size.
    limit_mb = max(20, 2 * len(frames) * fig.bbox.width * fig.bbox.height * 4 / 2**20)
    rc = {
        "animation.embed_limit": limit_mb,
        "animation.frame_format": "png",
        "savefig.dpi": "figure",
    }
    with matplotlib.rc_context(rc):
        player = anim.to_jshtml(default_mode="loop")
    # The player links its button icons from a CDN; nothing here loads from the internet
    # (the book's theme and Jupyter bring Font Awesome, and each button has a title).
    player = re.sub(r'<link rel="stylesheet"[^>]*font-awesome[^>]*>', "", player)
    return HTML(f'<div class="tl-animation">{player}</div>')


def save_gif(frames, path, fps=30):
    """Write frames to an animated GIF file.

    Args:
        frames: a non-empty list of ``(H, W, 3)`` uint8 frames.
        path: where to write the GIF.
        fps: frames per second.

    Returns:
        The path written.
    """
    from PIL import Image

    frames = _check_frames(frames)
    if fps <= 0:
        raise ArgumentError(f"fps must be > 0, got {fps!r}")
    # Each frame to a 256-colour palette with the fast octree method (PIL's default, the
    # adaptive palette, takes about 7x as long and looks no better on these flat drawings).
    images = [Image.fromarray(np.asarray(f)).quantize(method=Image.Quantize.FASTOCTREE)
              for f in frames]  # fmt: skip
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path
