"""The DQN's network (the chapter "The Deep Q-Network"): building it, acting with it, saving it.

:class:`QNetwork` is a multilayer perceptron from an observation to one Q-value per
action (the guide's Figure 5); :func:`make_network` draws its weights from a seed;
:func:`greedy_action` and :func:`greedy_policy` act with it; :func:`check_fits` says
whether it fits an environment; :func:`save_checkpoint` and :func:`load_checkpoint`
store it with the configs that trained it.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from torch import nn

from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn_config import (
    ACTIVATION_NAMES,
    DQNConfig,
    RunConfig,
    check_architecture,
    check_configs,
    config_from_dict,
    config_to_dict,
)
from tutorial_lib.errors import ArgumentError, CheckpointError
from tutorial_lib.gym_setup import env_name

__all__ = [
    "ACTIVATIONS",
    "CHECKPOINT_FORMAT",
    "GreedyPolicy",
    "QNetwork",
    "check_fits",
    "env_sizes",
    "greedy_action",
    "greedy_policy",
    "load_checkpoint",
    "make_network",
    "save_checkpoint",
]

#: The activations of :class:`QNetwork` by name (``"linear"`` means none).
ACTIVATIONS = {
    "tanh": nn.Tanh,
    "relu": nn.ReLU,
    "sigmoid": nn.Sigmoid,
    "elu": nn.ELU,
    "linear": nn.Identity,
}
assert tuple(ACTIVATIONS) == ACTIVATION_NAMES


class QNetwork(nn.Module):
    """A multilayer perceptron from an observation to one Q-value per action.

    The default is the guide's network: 4 inputs, tanh layers of 24 and 48
    units and a linear output (``output_activation=None``) of 2 Q-values.
    Activations are keys of :data:`ACTIVATIONS`.
    """

    def __init__(
        self, obs_dim, n_actions, hidden=(24, 48), activation="tanh", output_activation=None
    ):
        super().__init__()
        check_positive_int("obs_dim", obs_dim)
        check_positive_int("n_actions", n_actions)
        check_architecture(hidden, activation, output_activation)
        self.obs_dim, self.n_actions, self.hidden = obs_dim, n_actions, tuple(hidden)
        self.activation, self.output_activation = activation, output_activation
        layers, width = [], obs_dim
        for size in self.hidden:
            layers += [nn.Linear(width, size), ACTIVATIONS[activation]()]
            width = size
        layers += [nn.Linear(width, n_actions), ACTIVATIONS[output_activation or "linear"]()]
        self.layers = nn.Sequential(*layers)

    def forward(self, obs):
        """Q-values, shape ``(batch, n_actions)`` for obs of shape ``(batch, obs_dim)``."""
        return self.layers(obs)

    def architecture(self):
        """The constructor arguments, enough to rebuild this network."""
        keys = ("obs_dim", "n_actions", "hidden", "activation", "output_activation")
        return {key: getattr(self, key) for key in keys} | {"hidden": list(self.hidden)}


def make_network(obs_dim, n_actions, config, seed):
    """Build the :class:`QNetwork` of ``config`` with weights drawn from ``seed``.

    torch's global random state is saved and restored around the draw, so
    making a network never changes anyone else's random numbers.

    Args:
        obs_dim: length of the observation.
        n_actions: number of actions.
        config: a :class:`~tutorial_lib.dqn_config.DQNConfig` (for its hidden sizes and
            activations).
        seed: integer seed of the initial weights.

    Returns:
        QNetwork: the freshly initialised network.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return QNetwork(
            obs_dim, n_actions, config.hidden, config.activation, config.output_activation
        )


def greedy_action(network, obs):
    """The action of largest Q-value for one observation (the first one if several tie)."""
    with torch.inference_mode():
        q_values = network(torch.as_tensor(obs, dtype=torch.float32))
    return int(q_values.argmax())


class GreedyPolicy:
    """The greedy policy of a network: called on one observation, it returns an ``int`` action.

    ``check_fits(env)`` says, before the first step, whether the network takes ``env``'s
    observations and actions (:func:`check_fits`); the book's evaluators call it.
    """

    def __init__(self, network):
        self.network = network

    def __call__(self, obs):
        return greedy_action(self.network, obs)

    def check_fits(self, env):
        """Raise ``ArgumentError`` unless the network fits ``env`` (see :func:`check_fits`)."""
        check_fits(self.network, env)


def greedy_policy(network):
    """The greedy policy of ``network`` (a :class:`GreedyPolicy`): observation -> ``int`` action."""
    return GreedyPolicy(network)


def env_sizes(env, name="env"):
    """``(obs_dim, n_actions)`` of an environment a DQN can learn: a flat ``Box`` observation
    and a ``Discrete`` action space (anything else raises ``ArgumentError`` naming the space)."""
    if not isinstance(env.action_space, gym.spaces.Discrete):
        raise ArgumentError(
            f"{name}: a DQN needs a Discrete action space, got {env.action_space!r}"
        )
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ArgumentError(
            f"{name}: a DQN needs a flat Box observation space of shape (n,), got {space!r}"
        )
    return space.shape[0], int(env.action_space.n)


def network_sizes(network):
    """``(obs_dim, n_actions)`` of a network: a :class:`QNetwork`'s own, or those of the first
    and last ``nn.Linear`` of any other module (``None`` if it has none)."""
    if isinstance(network, QNetwork):
        return network.obs_dim, network.n_actions
    linears = [m for m in network.modules() if isinstance(m, nn.Linear)]
    return (linears[0].in_features, linears[-1].out_features) if linears else None


def check_fits(network, env, name="env"):
    """Raise ``ArgumentError`` unless ``network`` takes ``env``'s observations and actions.

    Args:
        network: a :class:`QNetwork` (or any module of ``nn.Linear`` layers, e.g. another
            library's Q-network; one without them is not checked).
        env: a ``gymnasium.Env``.
        name: what to call the environment in the message.
    """
    if not isinstance(network, nn.Module):
        hint = " (pass its .network)" if hasattr(network, "network") else ""
        raise ArgumentError(
            f"network must be a torch module such as a QNetwork, got {type(network).__name__}{hint}"
        )
    obs_dim, n_actions = env_sizes(env, name)
    sizes = network_sizes(network)
    if sizes is not None and sizes != (obs_dim, n_actions):
        raise ArgumentError(
            f"the network takes observations of size {sizes[0]} and chooses among "
            f"{sizes[1]} actions, but {name} ({env_name(env)}) has observations of size "
            f"{obs_dim} and {n_actions} actions"
        )


# ---------------------------------------------------------------------------
# Checkpoints
# ---------------------------------------------------------------------------

#: The format tag of a DQN checkpoint.
CHECKPOINT_FORMAT = "tutorial_lib.dqn/3"


def save_checkpoint(path, network, config, run=None):
    """Save a network's weights, and the configs that trained it, in one file.

    Only tensors, strings, numbers, lists and dicts are stored, so :func:`load_checkpoint`
    can read it with ``torch.load(..., weights_only=True)``.

    Args:
        path: file to write.
        network: a :class:`QNetwork`.
        config: the :class:`~tutorial_lib.dqn_config.DQNConfig`.
        run: the :class:`~tutorial_lib.dqn_config.RunConfig` (``None`` for
            :data:`~tutorial_lib.dqn_config.DEFAULT_RUN`).
    """
    if not isinstance(network, QNetwork):
        raise ArgumentError(f"network must be a QNetwork, got {type(network).__name__}")
    run = check_configs(config, run)
    built = (network.hidden, network.activation, network.output_activation)
    if built != (config.hidden, config.activation, config.output_activation):
        raise ArgumentError(
            f"network is not the network of config: it has hidden layers {network.hidden} with "
            f"activations {network.activation!r} / {network.output_activation!r}, config asks "
            f"for {config.hidden} with {config.activation!r} / {config.output_activation!r}"
        )
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "architecture": network.architecture(),
            "config": config_to_dict(config),
            "run": config_to_dict(run),
            "state_dict": network.state_dict(),
        },
        path,
    )


def load_checkpoint(path):
    """Load a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: the file.

    Returns:
        tuple: ``(network, config, run)``: the :class:`QNetwork` with its
        weights, the :class:`~tutorial_lib.dqn_config.DQNConfig` and the
        :class:`~tutorial_lib.dqn_config.RunConfig`.

    Raises:
        FileNotFoundError: there is no such file.
        CheckpointError: the file is not a readable DQN checkpoint, is one of an older format,
            or its weights do not fit the architecture it records.
    """
    try:
        data = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as error:
        raise CheckpointError(
            f"{path} is not a readable DQN checkpoint (nor a Q-table), or it is damaged: "
            f"{' '.join(str(error).split())[:200]}"
        ) from None
    found = data.get("format") if isinstance(data, dict) else None
    if found != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path} is not a tutorial_lib DQN checkpoint of format {CHECKPOINT_FORMAT!r} "
            f"(found {found!r}); train it again with this version of tutorial_lib"
        )
    try:
        config = config_from_dict(DQNConfig, data["config"])
        run = config_from_dict(RunConfig, data["run"])
        arch = data["architecture"]
        network = QNetwork(
            arch["obs_dim"], arch["n_actions"], tuple(arch["hidden"]), arch["activation"],
            arch["output_activation"],
        )  # fmt: skip
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"{path}: its configs are damaged: {error}") from None
    try:
        network.load_state_dict(data["state_dict"])
    except (KeyError, RuntimeError, TypeError) as error:
        raise CheckpointError(
            f"{path}: the weights do not fit the recorded architecture {arch}: "
            f"{' '.join(str(error).split())[:300]}"
        ) from None
    return network, config, run
