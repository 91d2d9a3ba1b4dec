"""``tutorial-lib evaluate``: a saved agent's greedy returns, and a GIF of one episode."""

import math
from pathlib import Path

from tutorial_lib.cli.common import (
    DQN_CHECKPOINT,
    TABULAR_CHECKPOINT,
    UsageError,
    positive_int,
    prepare_out_dir,
    seed_int,
)

# An evaluation GIF keeps at most this many frames (one every few steps), so that a 60 s swing
# episode stays a small file that is written in seconds.
GIF_MAX_FRAMES = 300


def add_parser(commands):
    """Add ``evaluate`` to the subcommands."""
    parser = commands.add_parser(
        "evaluate",
        help="greedy returns of a saved agent (and a GIF of one episode)",
        description=(
            "Run a saved agent greedily and print its returns; with --gif, also save one "
            "greedy episode as an animated GIF. Episode i starts from reset(seed=SEED + i)."
        ),
    )
    parser.add_argument(
        "checkpoint",
        type=Path,
        metavar="CHECKPOINT",
        help="a folder written by `train` (or the checkpoint file in it)",
    )
    parser.add_argument(
        "--episodes", type=positive_int, default=20, help="number of episodes (default 20)"
    )
    parser.add_argument(
        "--seed", type=seed_int, default=0, help="seed of the first episode (default 0)"
    )
    parser.add_argument(
        "--env", default=None, help="environment (default: the one the agent was trained on)"
    )
    parser.add_argument(
        "--gif",
        type=Path,
        default=None,
        metavar="PATH",
        help=(
            "also save the greedy episode from --seed as an animated GIF "
            f"(about {GIF_MAX_FRAMES} frames at most)"
        ),
    )
    parser.set_defaults(run=run)


def find_checkpoint(path):
    """The checkpoint file ``path`` names: the file itself, or the one in a ``train`` folder.

    Raises:
        UsageError: nothing is there, or the folder holds no checkpoint (or two).
    """
    path = Path(path)
    if path.is_dir():
        found = [path / name for name in (TABULAR_CHECKPOINT, DQN_CHECKPOINT)]
        found = [file for file in found if file.is_file()]
        if not found:
            raise UsageError(
                f"the folder {path} holds no {TABULAR_CHECKPOINT} or {DQN_CHECKPOINT} "
                "(the folders written by `tutorial-lib train --out` do)"
            )
        if len(found) > 1:
            raise UsageError(f"the folder {path} holds two checkpoints: name one of them")
        return found[0]
    if not path.is_file():
        raise UsageError(f"checkpoint {str(path)!r} does not exist")
    return path


class Agent:
    """A saved agent read back by the library module that wrote it.

    A ``.npz`` file is a Q-table (:func:`tutorial_lib.qtable.load_checkpoint`), anything
    else a DQN (:func:`tutorial_lib.dqn.load_checkpoint`); each raises ``CheckpointError``
    for a file that is not one.

    Attributes:
        kind: ``"tabular"`` or ``"dqn"``.
        policy: the greedy policy, a function from an observation to an action.
        env_id: the environment it was trained on (``None`` if the file names none).
    """

    def __init__(self, path):
        if path.suffix == ".npz":
            from tutorial_lib import qtable

            self.q_table, self.discretizer, self.env_id = qtable.load_checkpoint(path)
            self.kind, self.network = "tabular", None
            self.policy = qtable.greedy_policy(self.q_table, self.discretizer)
        else:
            from tutorial_lib import dqn

            self.network, _, protocol = dqn.load_checkpoint(path)
            self.kind, self.env_id = "dqn", protocol.env_id
            self.policy = dqn.greedy_policy(self.network)

    def evaluate(self, env_id, episodes, seed):
        """The greedy returns of ``episodes`` episodes of ``env_id``, episode ``i`` from
        ``seed + i``; an agent that does not fit the env stops before the first step."""
        if self.kind == "dqn":
            from tutorial_lib.dqn import evaluate

            # given the id, a CartPole's episodes run side by side
            return evaluate(self.network, env_id, episodes, seed)
        import gymnasium as gym

        from tutorial_lib.qtable import evaluate_greedy

        env = gym.make(env_id)
        try:
            return evaluate_greedy(env, self.q_table, self.discretizer, episodes, seed)
        finally:
            env.close()


def run(args):
    """Greedy returns of a saved agent over fresh episodes (and, on request, a GIF of one)."""
    import tutorial_lib

    if args.gif is not None:
        _check_gif_path(args.gif, args.created)
    checkpoint = find_checkpoint(args.checkpoint)
    agent = Agent(checkpoint)
    env_id = args.env or agent.env_id
    if env_id is None:
        raise UsageError("the checkpoint names no environment: pass --env")
    angles = None
    if env_id == tutorial_lib.SWING_ENV_ID:
        from tutorial_lib.swing import evaluate_swing

        scores = evaluate_swing(agent.policy, args.episodes, args.seed)
        returns, angles = scores["return"], scores["peak_rope_deg"]
    else:
        returns = agent.evaluate(env_id, args.episodes, args.seed)
    print(
        f"{agent.kind} agent {checkpoint} on {env_id}, {args.episodes} greedy episodes "
        f"from seed {args.seed}: mean return {returns.mean():.1f} "
        f"(std {returns.std():.1f}, min {returns.min():.1f}, max {returns.max():.1f})"
    )
    if angles is not None:
        print(
            f"largest swing angle of an episode: mean {angles.mean():.1f} deg "
            f"(min {angles.min():.1f}, max {angles.max():.1f})"
        )
    if args.gif is not None:
        total, frames, angle = save_episode_gif(env_id, agent.policy, args.seed, args.gif)
        reached = f", largest swing angle {angle:.1f} deg" if angle is not None else ""
        print(
            f"wrote {args.gif}: one greedy episode from seed {args.seed}, return {total:.1f}"
            f"{reached}, {frames} frames"
        )


def _check_gif_path(path, created):
    """Raise UsageError unless ``path`` ends in ``.gif`` and its folder can be written."""
    if path.suffix.lower() != ".gif":
        raise UsageError(f"--gif must name a .gif file, got {path}")
    if path.is_dir():
        raise UsageError(f"--gif names a folder, not a file: {path}")
    prepare_out_dir(path.parent, created)


def _make_render_env(env_id):
    """``env_id`` made to render RGB frames without a screen."""
    import gymnasium as gym

    import tutorial_lib
    from tutorial_lib.gym_setup import make_cartpole
    from tutorial_lib.swing import make_swing

    if env_id in ("CartPole-v0", "CartPole-v1"):
        return make_cartpole(env_id.removeprefix("CartPole-"), render_mode="rgb_array")
    if env_id == tutorial_lib.SWING_ENV_ID:
        return make_swing(render_mode="rgb_array")
    return gym.make(env_id, render_mode="rgb_array")


def save_episode_gif(env_id, policy, seed, path):
    """Run one episode of ``policy`` on ``env_id`` from ``reset(seed=seed)``; save it as a GIF.

    One frame every few steps is kept, so that the GIF has about :data:`GIF_MAX_FRAMES`
    frames at most; it plays in real time.

    Returns:
        tuple: ``(episode return, number of frames, largest swing angle in degrees or None)``.
    """
    from tutorial_lib.gym_setup import run_episode, save_gif
    from tutorial_lib.swing import SwingEnv, run_swing_episode

    env = _make_render_env(env_id)
    try:
        max_steps = env.spec.max_episode_steps if env.spec is not None else None
        every = max(1, math.ceil((max_steps or GIF_MAX_FRAMES) / GIF_MAX_FRAMES))
        fps = env.metadata.get("render_fps") or 30
        if isinstance(env.unwrapped, SwingEnv):
            episode = run_swing_episode(
                env, policy, seed=seed, record_frames=True, frame_every=every
            )
            frames, total, angle = episode.frames, episode.total_reward, episode.max_amplitude_deg
        else:
            episode = run_episode(env, policy, seed=seed, record_frames=True)
            frames, total, angle = episode.frames[::every], episode.total_reward, None
    finally:
        env.close()
    save_gif(frames, path, fps=fps / every)
    return total, len(frames), angle
