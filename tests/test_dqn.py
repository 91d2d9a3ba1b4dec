"""Tests of tutorial_lib.dqn: network, targets, training, checkpoints.

The chapters "The Deep Q-Network" and "Making DQN reliable" teach it.

The configs are tested in tests/test_dqn_config.py, the memory in tests/test_replay.py and
the greedy evaluation in tests/test_dqn_run.py.
"""

import io
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

import tutorial_lib.dqn as dqn
from tutorial_lib import dqn_run, qtable
from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn import (
    DEFAULT_RUN,
    GUIDE,
    GUIDE_RUN,
    TUNED,
    TUNED_RUN,
    Batch,
    DQNConfig,
    Episodes,
    GuideEpsilon,
    LinearEpsilon,
    QNetwork,
    RunConfig,
    Steps,
    check_fits,
    dqn_targets,
    epsilon_at,
    greedy_action,
    greedy_policy,
    guide_epsilon,
    guide_replay_targets,
    linear_epsilon,
    load_checkpoint,
    make_network,
    replay_step,
    save_checkpoint,
    train_dqn,
)
from tutorial_lib.dqn_config import config_to_dict
from tutorial_lib.errors import ArgumentError, CheckpointError

# The guide's CartPole-v0 is deprecated in Gymnasium; the warning is expected here.
pytestmark = [
    pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date"),
    pytest.mark.usefixtures("one_torch_thread"),  # conftest: tiny networks, one thread
]


def _params(network):
    return [p.detach().clone() for p in network.parameters()]


def _same(params_a, params_b):
    return all(torch.equal(a, b) for a, b in zip(params_a, params_b, strict=True))


# --- the network ---------------------------------------------------------------


def test_qnetwork_default_is_the_guides_4_24_48_2_tanh_linear():
    net = QNetwork(4, 2)
    linears = [m for m in net.layers if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(4, 24), (24, 48), (48, 2)]
    assert isinstance(net.layers[1], torch.nn.Tanh) and isinstance(net.layers[3], torch.nn.Tanh)
    assert isinstance(net.layers[-1], torch.nn.Identity)  # linear output
    assert sum(p.numel() for p in net.parameters()) == 4 * 24 + 24 + 24 * 48 + 48 + 48 * 2 + 2
    assert net(torch.zeros(7, 4)).shape == (7, 2)


def test_qnetwork_relu_output_cannot_go_negative():
    net = make_network(4, 3, GUIDE.replace(activation="relu", output_activation="relu"), seed=0)
    q = net(torch.randn(100, 4, generator=torch.Generator().manual_seed(1)) * 5)
    assert q.shape == (100, 3) and (q >= 0).all() and (q == 0).any()


@pytest.mark.parametrize(
    "hidden, activation, output, last",
    [
        ((24, 48), "tanh", None, torch.nn.Identity),
        ((8,), "relu", "relu", torch.nn.ReLU),
        ((16, 8, 4), "sigmoid", "linear", torch.nn.Identity),
        ((), "elu", "tanh", torch.nn.Tanh),
    ],
)
def test_qnetwork_is_a_plain_sequential_of_linear_activation_pairs(
    hidden, activation, output, last
):
    net = QNetwork(5, 3, hidden, activation, output)
    assert type(net.layers) is torch.nn.Sequential and len(net.layers) == 2 * (len(hidden) + 1)
    widths = [5, *hidden, 3]
    for i, (linear, act) in enumerate(zip(net.layers[::2], net.layers[1::2], strict=True)):
        assert isinstance(linear, torch.nn.Linear)
        assert (linear.in_features, linear.out_features) == (widths[i], widths[i + 1])
        expected = last if i == len(hidden) else dqn.ACTIVATIONS[activation]
        assert type(act) is expected
    # architecture() rebuilds the same network
    arch = net.architecture()
    assert arch == {
        "obs_dim": 5,
        "n_actions": 3,
        "hidden": list(hidden),
        "activation": activation,
        "output_activation": output,
    }
    twin = QNetwork(**arch)
    twin.load_state_dict(net.state_dict())
    x = torch.randn(6, 5, generator=torch.Generator().manual_seed(0))
    assert torch.equal(twin(x), net(x))


def test_make_network_is_seeded_and_leaves_global_rng_alone():
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    a = make_network(4, 2, GUIDE, seed=5)
    after = torch.rand(1)
    b = make_network(4, 2, GUIDE, seed=5)
    c = make_network(4, 2, GUIDE, seed=6)
    assert torch.equal(before, after)  # global stream untouched
    assert torch.equal(a.layers[0].weight, b.layers[0].weight)
    assert not torch.equal(a.layers[0].weight, c.layers[0].weight)
    d = make_network(4, 3, TUNED, seed=0)
    assert d.hidden == TUNED.hidden and d.activation == "relu" and d.n_actions == 3


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"obs_dim": 0}, "obs_dim"),
        ({"n_actions": -1}, "n_actions"),
        ({"activation": "gelu"}, "activation"),
        ({"output_activation": "softmax"}, "output_activation"),
        ({"hidden": (8, 0)}, "hidden"),
    ],
)
def test_qnetwork_bad_arguments_name_the_argument(kwargs, name):
    args = {"obs_dim": 4, "n_actions": 2, **kwargs}
    with pytest.raises(ArgumentError, match=name):
        QNetwork(**args)


@pytest.mark.parametrize(
    "activation, output",
    [("tanh", None), ("relu", None), ("sigmoid", "tanh"), ("elu", "sigmoid"), ("linear", "elu")],
)
def test_greedy_action_is_the_argmax_of_forward(activation, output):
    torch.manual_seed(0)
    net = QNetwork(6, 5, hidden=(16, 8), activation=activation, output_activation=output)
    with torch.no_grad():
        for p in net.parameters():  # large weights, so that every action wins somewhere
            p.normal_()
    obs = np.random.default_rng(0).normal(size=(200, 6)).astype(np.float32)
    with torch.no_grad():
        q = net(torch.from_numpy(obs)).numpy()
    policy = greedy_policy(net)
    actions, clear = [], 0
    for o, row in zip(obs, q, strict=True):
        action = greedy_action(net, o)
        assert isinstance(action, int) and policy(o) == action
        # the first of the largest Q-values of the network on this observation
        with torch.no_grad():
            own = net(torch.from_numpy(o)).numpy()
        assert action == int(np.flatnonzero(own == own.max())[0])
        # and the batched forward's argmax wherever no near tie leaves room for rounding
        top = np.sort(row)[-2:]
        if top[1] - top[0] > 1e-4:
            assert action == int(row.argmax())
            clear += 1
        actions.append(action)
    assert clear >= 20 and len(set(actions)) > 1  # the check covers more than one action
    # a float64 observation, and a plain list, are taken as float32
    assert greedy_action(net, obs[0].astype(np.float64)) == actions[0]
    assert greedy_action(net, obs[0].tolist()) == actions[0]


def test_greedy_action_takes_the_first_action_on_ties_and_follows_the_weights():
    net = QNetwork(6, 5, hidden=(16, 8))
    last = net.layers[-2]  # the output Linear
    obs = np.random.default_rng(1).normal(size=6).astype(np.float32)
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0.0, 2.0, 0.0, 2.0, 1.0]))
    assert greedy_action(net, obs) == 1  # tie between 1 and 3: the first
    with torch.no_grad():
        last.bias.zero_()
    assert greedy_action(net, obs) == 0  # all tied
    with torch.no_grad():
        last.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 5.0, 0.0]))
    assert greedy_action(net, obs) == 3  # an in-place change is followed
    last.bias = torch.nn.Parameter(torch.tensor([0.0, 0.0, 0.0, 0.0, 5.0]))
    assert greedy_action(net, obs) == 4  # and so is a new tensor


def test_greedy_action_with_a_wrong_shape_raises():
    net = QNetwork(6, 2, hidden=(8,))
    with pytest.raises(RuntimeError):
        greedy_action(net, np.zeros(4, dtype=np.float32))
    with pytest.raises(RuntimeError):
        greedy_policy(net)(np.zeros(7, dtype=np.float32))


def test_network_pickles_and_acts_the_same():
    net = QNetwork(4, 2, hidden=(8, 8), activation="elu")
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(generator=torch.Generator().manual_seed(0))
    twin = pickle.loads(pickle.dumps(net))
    assert type(twin) is QNetwork and twin.architecture() == net.architecture()
    obs = np.random.default_rng(2).normal(size=(100, 4)).astype(np.float32)
    actions = [greedy_action(net, o) for o in obs]
    assert [greedy_action(twin, o) for o in obs] == actions and len(set(actions)) == 2
    assert torch.equal(twin(torch.from_numpy(obs)), net(torch.from_numpy(obs)))
    # a copy, not a view: changing it leaves the original alone
    with torch.no_grad():
        twin.layers[-2].bias.add_(100.0)
    assert not torch.equal(twin.layers[-2].bias, net.layers[-2].bias)


def test_check_fits_wants_both_the_observation_size_and_the_number_of_actions():
    acrobot = gym.make("Acrobot-v1")  # observations of size 6, 3 actions
    assert check_fits(QNetwork(6, 3), acrobot) is None
    with pytest.raises(ArgumentError, match=r"among 2 actions, but env \(Acrobot-v1\) has obs"):
        check_fits(QNetwork(6, 2), acrobot)
    with pytest.raises(ArgumentError, match=r"of size 4 and .* but the lab's env \(Acrobot-v1\)"):
        check_fits(QNetwork(4, 3), acrobot, name="the lab's env")


# --- schedules -----------------------------------------------------------------


def test_guide_epsilon_is_over_after_ten_episodes():
    eps = [guide_epsilon(e) for e in range(12)]
    expected = [1.0, 0.70, 0.53, 0.40, 0.30, 0.22, 0.16, 0.099, 0.048, 0.01, 0.01, 0.01]
    np.testing.assert_allclose(eps, expected, atol=0.006)
    assert eps[9] == 0.01 and eps[8] > 0.01


def test_linear_epsilon():
    assert linear_epsilon(0, 1.0, 0.05, 1000) == 1.0
    assert linear_epsilon(500, 1.0, 0.05, 1000) == pytest.approx(0.525)
    assert linear_epsilon(5000, 1.0, 0.05, 1000) == pytest.approx(0.05)


def test_epsilon_at_follows_the_configs_schedule():
    # the guide's: per episode, whatever the step; both schedules start at 1
    for episode, step in ((0, 0), (3, 70), (3, 5000), (50, 10)):
        assert epsilon_at(GUIDE, episode, step) == guide_epsilon(episode, 1.0, 0.01, 0.995)
    assert epsilon_at(GUIDE.replace(epsilon=GuideEpsilon(end=0.2)), 40, 0) == 0.2
    # the tuned one: per step, whatever the episode
    for episode, step in ((0, 0), (0, 1500), (9, 1500), (9, 10**6)):
        assert epsilon_at(TUNED, episode, step) == linear_epsilon(step, 1.0, 0.02, 3000)
    assert epsilon_at(TUNED, 0, 0) == 1.0 and epsilon_at(TUNED, 0, 3000) == pytest.approx(0.02)


# --- the targets ---------------------------------------------------------------


def _fixed_batch(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Batch(
        obs=torch.randn(n, 4, generator=g),
        actions=torch.randint(0, 2, (n,), generator=g),
        rewards=torch.ones(n),
        next_obs=torch.randn(n, 4, generator=g),
        terminated=torch.rand(n, generator=g) < 0.3,
    )


def test_batched_targets_equal_the_guides_transition_by_transition_loop():
    net = make_network(4, 2, GUIDE, seed=0)
    batch = _fixed_batch()
    assert batch.terminated.any() and (~batch.terminated).any()
    for gamma in (1.0, 0.9):
        batched = dqn_targets(batch, net, gamma)
        looped = guide_replay_targets(net, batch, gamma)
        torch.testing.assert_close(batched, looped, rtol=0, atol=1e-6)
        # terminated transitions get the bare reward
        assert torch.equal(batched[batch.terminated], batch.rewards[batch.terminated])


def test_double_dqn_target_uses_online_argmax_and_target_value():
    online = make_network(4, 2, GUIDE, seed=1)
    target = make_network(4, 2, GUIDE, seed=2)
    batch = _fixed_batch(seed=3)
    got = dqn_targets(batch, target, 0.9, online_network=online)
    with torch.no_grad():
        a = online(batch.next_obs).argmax(1)
        value = target(batch.next_obs)[torch.arange(64), a]
    expected = batch.rewards + 0.9 * value * (~batch.terminated)
    torch.testing.assert_close(got, expected)
    # and it differs from the plain max somewhere
    plain = dqn_targets(batch, target, 0.9)
    assert (plain >= got - 1e-6).all() and (plain > got + 1e-6).any()


def test_replay_step_moves_q_towards_the_target():
    cfg = GUIDE.replace(lr_decay=0.0)
    net = make_network(4, 2, cfg, seed=0)
    opt = torch.optim.Adam(net.parameters(), lr=0.01)
    batch = _fixed_batch()
    losses = [replay_step(net, net, opt, batch, cfg.replace(gamma=0.0)) for _ in range(50)]
    assert losses[-1] < 0.1 * losses[0]
    # gamma 0: the target is the reward, 1
    with torch.no_grad():
        q = net(batch.obs).gather(1, batch.actions[:, None]).squeeze(1)
    assert abs(float(q.mean()) - 1.0) < 0.1


@pytest.mark.parametrize(
    "changes",
    [
        {"loss": "huber", "max_grad_norm": 0.05, "n_step": 3, "gamma": 0.9},
        {"loss": "mse", "max_grad_norm": 0.05, "double_dqn": True},
        {"loss": "mse", "max_grad_norm": None},
        {"loss": "huber", "max_grad_norm": 1e6, "double_dqn": True, "n_step": 2, "gamma": 0.8},
    ],
)
def test_replay_step_is_the_gradient_step_by_hand(changes):
    """Targets (gamma ** n, Double DQN), loss, backward, clip_grad_norm_, optimiser step."""
    cfg = TUNED.replace(hidden=(16,), **changes)
    online, by_hand = make_network(4, 2, cfg, seed=0), make_network(4, 2, cfg, seed=0)
    target = make_network(4, 2, cfg, seed=1)
    batch = _fixed_batch(seed=4)
    opt = torch.optim.SGD(online.parameters(), lr=0.1)  # SGD: a clipped step is a shorter step
    opt_by_hand = torch.optim.SGD(by_hand.parameters(), lr=0.1)
    before = _params(online)

    loss = replay_step(online, target, opt, batch, cfg)

    gamma = cfg.gamma**cfg.n_step
    with torch.no_grad():
        next_q = target(batch.next_obs)
        if cfg.double_dqn:
            next_q = next_q.gather(1, by_hand(batch.next_obs).argmax(1, keepdim=True))
        targets = batch.rewards + gamma * next_q.max(1).values * (~batch.terminated)
    q = by_hand(batch.obs).gather(1, batch.actions[:, None]).squeeze(1)
    loss_fn = (
        torch.nn.functional.smooth_l1_loss if cfg.loss == "huber" else torch.nn.functional.mse_loss
    )
    expected_loss = loss_fn(q, targets)
    opt_by_hand.zero_grad()
    expected_loss.backward()
    raw_norm = float(
        torch.linalg.vector_norm(torch.cat([p.grad.flatten() for p in by_hand.parameters()]))
    )
    if cfg.max_grad_norm is not None:
        torch.nn.utils.clip_grad_norm_(by_hand.parameters(), cfg.max_grad_norm)
    opt_by_hand.step()

    assert loss == pytest.approx(expected_loss.item(), rel=1e-6)
    for p, p_hand in zip(online.parameters(), by_hand.parameters(), strict=True):
        torch.testing.assert_close(p, p_hand, rtol=1e-6, atol=1e-7)
    assert not _same(before, _params(online))  # the step moved the weights
    # the gradient the step used (left in .grad) has the clipped norm
    norm = float(
        torch.linalg.vector_norm(torch.cat([p.grad.flatten() for p in online.parameters()]))
    )
    if cfg.max_grad_norm is None or raw_norm <= cfg.max_grad_norm:
        assert norm == pytest.approx(raw_norm, rel=1e-5)
    else:
        assert norm == pytest.approx(cfg.max_grad_norm, rel=1e-4) and raw_norm > 2 * norm


def test_clipping_changes_the_step_only_when_the_norm_is_above_the_limit():
    batch = _fixed_batch(seed=6)
    results = {}
    for limit in (None, 0.01, 1e6):
        cfg = TUNED.replace(hidden=(16,), max_grad_norm=limit)
        net = make_network(4, 2, cfg, seed=0)
        opt = torch.optim.SGD(net.parameters(), lr=0.1)
        replay_step(net, net, opt, batch, cfg)
        results[limit] = _params(net)
    assert _same(results[None], results[1e6])  # a limit far above the norm changes nothing
    assert not _same(results[None], results[0.01])


# --- environments --------------------------------------------------------------


def test_train_rejects_non_discrete_actions_and_non_flat_observations():
    one = RunConfig(env_id=None, max_episodes=1)
    with pytest.raises(ArgumentError, match="env_id_or_env: a DQN needs a Discrete action space"):
        train_dqn("Pendulum-v1", GUIDE, seed=0, run=one, progress=False)

    class ImageEnv(gym.Env):
        observation_space = gym.spaces.Box(0, 1, shape=(8, 8), dtype=np.float32)
        action_space = gym.spaces.Discrete(2)

    with pytest.raises(ArgumentError, match=r"a DQN needs a flat Box observation space of shape"):
        train_dqn(ImageEnv(), GUIDE, seed=0, run=one, progress=False)
    with pytest.raises(ArgumentError, match="env_id_or_env must be a Gymnasium id or gymnasium"):
        train_dqn(42, GUIDE, seed=0, run=one, progress=False)
    with pytest.raises(ArgumentError, match="config must be a DQNConfig, got dict"):
        train_dqn("CartPole-v1", {"lr": 0.1}, seed=0, run=one, progress=False)
    with pytest.raises(ArgumentError, match="config must be a DQNConfig, got RunConfig"):
        train_dqn("CartPole-v1", GUIDE_RUN, seed=0, progress=False)
    with pytest.raises(ArgumentError, match="run must be a RunConfig or None, got dict"):
        train_dqn("CartPole-v1", GUIDE, seed=0, run={"max_episodes": 1}, progress=False)
    with pytest.raises(ArgumentError, match="run must be a RunConfig or None, got DQNConfig"):
        train_dqn("CartPole-v1", GUIDE, seed=0, run=TUNED, progress=False)
    with pytest.raises(ArgumentError, match="seed must be an integer >= 0, got -1"):
        train_dqn("CartPole-v1", GUIDE, seed=-1, run=one, progress=False)
    # a run made for another env says which, and how to train on this one
    with pytest.raises(
        ArgumentError,
        match=r"run.env_id is 'CartPole-v0' but the environment is 'CartPole-v1'.*"
        r"run.replace\(env_id='CartPole-v1'\)",
    ):
        train_dqn("CartPole-v1", GUIDE, seed=0, run=GUIDE_RUN, progress=False)


class _Corridor(gym.Env):
    """Walk right along 4 cells for reward 1 at the end; a time limit of 6 steps.

    The episode only ever ends by truncation, like the swing of "The pymunk swing".
    """

    observation_space = gym.spaces.Box(0.0, 1.0, shape=(3,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 0.0, 1.0], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.array([self.t / 6, float(action), 1.0], dtype=np.float32)
        return obs, float(action), False, self.t >= 6, {}


class _Recorded(_Corridor):
    """The corridor, remembering each observation it was acted on from and each action."""

    def __init__(self):
        self.seen, self.actions = [], []

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed)
        self.obs = obs
        return obs, info

    def step(self, action):
        self.seen.append(self.obs)
        self.actions.append(action)
        obs, *rest = super().step(action)
        self.obs = obs
        return obs, *rest


_ANY_ENV = RunConfig(env_id=None)


def test_truncation_bootstraps_unless_told_otherwise(monkeypatch):
    """Time-limit ends are stored as not terminated (the future goes on)."""
    stored = []
    original_add = dqn.ReplayBuffer.add

    def spy(self, obs, action, reward, next_obs, terminated):
        stored.append(bool(terminated))
        original_add(self, obs, action, reward, next_obs, terminated)

    monkeypatch.setattr(dqn.ReplayBuffer, "add", spy)
    cfg = DQNConfig(hidden=(8,), learning_starts=4)
    run = _ANY_ENV.replace(max_episodes=3)
    result = train_dqn(_Corridor(), cfg, seed=0, run=run, progress=False)
    assert result.lengths.tolist() == [6, 6, 6] and stored == [False] * 18
    stored.clear()
    train_dqn(
        _Corridor(), cfg.replace(truncation_is_terminal=True), seed=0, run=run, progress=False
    )
    # each ending goes into the memory, then into the memory of endings as well
    assert stored == ([False] * 5 + [True, True]) * 3


def test_n_step_training_stores_n_step_returns_and_bootstraps_with_gamma_n(monkeypatch):
    stored, gammas = [], []
    original_add, original_targets = dqn.ReplayBuffer.add, dqn.dqn_targets

    def spy_add(self, obs, action, reward, next_obs, terminated):
        stored.append((float(reward), bool(terminated)))
        original_add(self, obs, action, reward, next_obs, terminated)

    def spy_targets(batch, target_network, gamma, online_network=None):
        gammas.append(gamma)
        return original_targets(batch, target_network, gamma, online_network)

    monkeypatch.setattr(dqn.ReplayBuffer, "add", spy_add)
    monkeypatch.setattr(dqn, "dqn_targets", spy_targets)
    env = _Recorded()
    cfg = DQNConfig(hidden=(8,), learning_starts=2, n_step=3, gamma=0.5)
    result = train_dqn(env, cfg, seed=0, run=_ANY_ENV.replace(max_episodes=2), progress=False)
    # 6-step episodes cut by the time limit: 4 complete 3-step transitions each,
    # the last 2 steps dropped. The reward of a step is its action (1 = right).
    actions = env.actions
    assert result.lengths.tolist() == [6, 6] and len(actions) == 12
    expected = [
        a[t] + 0.5 * a[t + 1] + 0.25 * a[t + 2]
        for a in (actions[:6], actions[6:])
        for t in range(4)
    ]
    assert [r for r, _ in stored] == expected and not any(term for _, term in stored)
    assert len(set(actions)) == 2  # both actions were taken, so the sums really vary
    assert len(gammas) == len(result.losses) > 0 and set(gammas) == {0.5**3}


def test_step_budget_and_custom_env_instance():
    cfg = DQNConfig(hidden=(8,), learning_starts=8)
    run = _ANY_ENV.replace(max_episodes=None, max_steps=40)
    result = train_dqn(_Corridor(), cfg, seed=1, run=run, progress=False)
    assert result.steps == 40 and result.run == run and result.stopped_by == "budget"
    assert len(result.returns) == 6  # 6 full episodes of 6 steps; the 7th was cut at step 40
    assert len(result.losses) == 40 - 8 + 1  # one update per step from the 8th on
    assert result.solved_episode is None and not result.solved  # no threshold for this env
    # both budgets: whichever ends first
    both = train_dqn(_Corridor(), cfg, seed=1, run=run.replace(max_episodes=3), progress=False)
    assert both.steps == 18 and len(both.returns) == 3


def test_a_run_that_solved_ends_its_progress_bar_as_done_and_says_why(monkeypatch):
    # any return of the corridor reaches 0: solved once 3 episodes are in, then it stops
    cfg = DQNConfig(hidden=(8,), learning_starts=8)
    run = _ANY_ENV.replace(max_episodes=10, solved_threshold=0.0, solved_window=3,
                           stop_when_solved=True)  # fmt: skip
    stderr = io.StringIO()
    monkeypatch.setattr("sys.stderr", stderr)
    result = train_dqn(_Corridor(), cfg, seed=1, run=run)
    assert result.solved_episode == 3 == len(result.returns) and result.stopped_by == "solved"
    last_line = stderr.getvalue().split("\r")[-1]
    assert "DQN: 100%" in last_line and "3/3" in last_line
    assert "solved at episode 3" in last_line


# --- exploration ---------------------------------------------------------------


def test_epsilon_greedy_draws_the_coin_then_the_random_action():
    """Each step: explore_rng.random() < epsilon, then explore_rng.integers(n_actions)."""
    # no gradient step in this run (memory never reaches learning_starts): the
    # greedy action is the one of the initial network throughout
    cfg = DQNConfig(
        hidden=(8,), buffer_capacity=100, learning_starts=100, epsilon=LinearEpsilon(1.0, 0.05, 30)
    )
    env = _Recorded()
    result = train_dqn(env, cfg, seed=7, run=_ANY_ENV.replace(max_episodes=10), progress=False)
    assert len(result.losses) == 0 and len(env.actions) == 60
    initial = make_network(3, 2, cfg, seed=7)
    assert _same(_params(result.network), _params(initial))
    explore_rng, _ = dqn_run.random_streams(7)
    expected, explored, exploited = [], 0, 0
    for step, obs in enumerate(env.seen):
        if explore_rng.random() < linear_epsilon(step, 1.0, 0.05, 30):
            expected.append(int(explore_rng.integers(2)))
            explored += 1
        else:
            expected.append(greedy_action(initial, obs))
            exploited += 1
    assert env.actions == expected and explored > 5 and exploited > 5
    assert all(type(a) is int for a in env.actions)
    # the epsilons of the result: the schedule at the start of each episode
    np.testing.assert_allclose(
        result.epsilons, [linear_epsilon(6 * e, 1.0, 0.05, 30) for e in range(10)]
    )


# --- gradient steps, learning rate, target network -----------------------------


def _spy_replays(monkeypatch, env=None):
    """Record every replay_step call of train_dqn (and the step count at the call)."""
    calls = []
    real = dqn.replay_step

    def spy(network, target_network, optimizer, batch, config):
        calls.append(
            {
                "step": None if env is None else len(env.actions),
                "online": _params(network),
                "target": _params(target_network),
                "target_is_online": target_network is network,
                "lr": optimizer.param_groups[0]["lr"],
                "optimizer": optimizer,
                "batch": len(batch.rewards),
            }
        )
        loss = real(network, target_network, optimizer, batch, config)
        calls[-1]["loss"] = loss
        return loss

    monkeypatch.setattr(dqn, "replay_step", spy)
    return calls


class _CountingCartPole(gym.Wrapper):
    def __init__(self, env_id):
        super().__init__(gym.make(env_id))
        self.actions = []

    def step(self, action):
        self.actions.append(action)
        return self.env.step(action)


def test_train_every_episodes_is_one_gradient_step_per_n_episodes(monkeypatch):
    env = _CountingCartPole("CartPole-v0")
    calls = _spy_replays(monkeypatch, env)
    run = GUIDE_RUN.replace(max_episodes=12)
    result = train_dqn(env, GUIDE, seed=0, run=run, progress=False)
    ends = np.cumsum(result.lengths).tolist()
    assert [c["step"] for c in calls] == ends  # one after each episode, at its last step
    assert [c["loss"] for c in calls] == result.losses.tolist()
    # batches of all the memory until it holds 64 transitions
    assert [c["batch"] for c in calls] == [min(64, n) for n in ends]
    # the guide's Keras-style decay: lr / (1 + 0.01 k) for the k-th step
    np.testing.assert_allclose(
        [c["lr"] for c in calls], [0.01 / (1 + 0.01 * k) for k in range(12)], rtol=1e-12
    )
    assert all(isinstance(c["optimizer"], torch.optim.Adam) for c in calls)
    assert len({id(c["optimizer"]) for c in calls}) == 1  # one optimiser for the run
    assert all(c["target_is_online"] for c in calls)  # the guide has no target network
    calls.clear()
    env.actions.clear()
    every3 = train_dqn(env, GUIDE.replace(train_every=Episodes(3)), seed=0, run=run, progress=False)
    assert [c["step"] for c in calls] == np.cumsum(every3.lengths).tolist()[2::3]
    assert len(every3.losses) == 4


def test_train_every_steps_is_one_gradient_step_per_n_environment_steps(monkeypatch):
    env = _CountingCartPole("CartPole-v1")
    calls = _spy_replays(monkeypatch, env)
    cfg = TUNED.replace(hidden=(16,), n_step=1, learning_starts=50, train_every=Steps(4))
    run = TUNED_RUN.replace(max_steps=300)
    result = train_dqn(env, cfg, seed=0, run=run, progress=False)
    assert result.steps == 300
    # n = 1: the memory holds one transition per step, so learning starts at step 50,
    # then every 4th step: 52, 56, ..., 300
    assert [c["step"] for c in calls] == list(range(52, 301, 4))
    assert len(result.losses) == len(calls) == 63  # about (300 - 50) / 4
    assert [c["loss"] for c in calls] == result.losses.tolist()
    assert [c["batch"] for c in calls] == [min(64, c["step"]) for c in calls]
    assert all(c["lr"] == 5e-3 for c in calls)  # no decay


def test_endings_per_batch_puts_the_episodes_endings_into_every_batch(monkeypatch):
    env = _CountingCartPole("CartPole-v1")
    batches = []
    real = dqn.replay_step

    def spy(network, target_network, optimizer, batch, config):
        batches.append((len(env.actions), batch.terminated.clone()))
        return real(network, target_network, optimizer, batch, config)

    monkeypatch.setattr(dqn, "replay_step", spy)
    cfg = TUNED.replace(hidden=(16,), n_step=1, learning_starts=1, endings_per_batch=8)
    result = train_dqn(env, cfg, seed=0, run=TUNED_RUN.replace(max_steps=600), progress=False)
    first_end = int(result.lengths[0])  # the first episode ended by falling, not by the limit
    assert 8 < first_end < 500
    before = [t for step, t in batches if step < first_end]
    after = [t for step, t in batches if step >= first_end]
    assert before and after and all(len(t) == min(64, step) for step, t in batches)
    # no ending yet: the whole batch from the memory, none terminal
    assert not any(t.any() for t in before)
    # then the last 8 of every batch are endings; the other 56 only now and then
    assert all(t[-8:].all() for t in after)
    assert sum(int(t[:-8].sum()) for t in after) < 56 * len(after) / 10


def test_target_network_is_copied_after_every_multiple_of_target_update_every_steps(monkeypatch):
    """Steps(5): a copy after environment steps 5, 10, 15, ..., wherever the updates fall.

    Gradient steps come every 2 environment steps, so a period counted in gradient steps
    (every 10 environment steps) would give other targets.
    """
    env = _CountingCartPole("CartPole-v1")
    calls = _spy_replays(monkeypatch, env)
    cfg = TUNED.replace(
        hidden=(16,), n_step=1, learning_starts=32, train_every=Steps(2),
        target_update_every=Steps(5),
    )  # fmt: skip
    result = train_dqn(env, cfg, seed=0, run=TUNED_RUN.replace(max_steps=120), progress=False)
    assert [c["step"] for c in calls] == list(range(32, 121, 2))
    assert not any(c["target_is_online"] for c in calls)  # a network of its own
    fresh = make_network(4, 2, cfg, seed=0)
    assert _same(calls[0]["online"], _params(fresh)) and _same(calls[0]["target"], _params(fresh))
    moved_on = 0
    for call in calls:
        synced = 5 * ((call["step"] - 1) // 5)  # the last copy before this step's update
        # the online weights of that copy: those the first update after it started from
        first_after = next(c for c in calls if c["step"] > synced)
        assert _same(call["target"], first_after["online"]), call["step"]
        if first_after is not call:
            assert not _same(call["target"], call["online"])  # the online network moved on
            moved_on += 1
    assert 0 < moved_on < len(calls)
    assert not _same(_params(result.network), _params(fresh))  # training changed the network


def test_a_target_copied_before_every_update_is_no_target_network():
    """With a copy after every update and none in between, the targets are the online
    network's own: the run is the one without a target network, step for step."""
    run = TUNED_RUN.replace(max_steps=200)
    cfg = TUNED.replace(hidden=(16,), n_step=1, learning_starts=32, train_every=Steps(4))

    def train(target_update_every):
        config = cfg.replace(target_update_every=target_update_every)
        return train_dqn("CartPole-v1", config, seed=0, run=run, progress=False)

    plain = train(None)
    assert len(plain.losses) == 43  # steps 32, 36, ..., 200
    for period in (Steps(1), Steps(2), Steps(4)):  # a copy at each multiple of 4, at least
        same = train(period)
        assert np.array_equal(same.losses, plain.losses), period
        assert _same(_params(same.network), _params(plain.network)), period
    # a copy every 8 steps: every other update bootstraps from the network of 4 steps before
    lagging = train(Steps(8))
    assert np.array_equal(lagging.losses[:2], plain.losses[:2])  # steps 32 and 36: the same
    assert not np.array_equal(lagging.losses, plain.losses)


# --- training ------------------------------------------------------------------


def test_train_is_reproducible_and_seed_dependent():
    run = GUIDE_RUN.replace(max_episodes=25)
    a = train_dqn("CartPole-v0", GUIDE, seed=3, run=run, progress=False)
    b = train_dqn("CartPole-v0", GUIDE, seed=3, run=run, progress=False)
    c = train_dqn("CartPole-v0", GUIDE, seed=4, run=run, progress=False)
    assert np.array_equal(a.returns, b.returns) and np.array_equal(a.losses, b.losses)
    assert _same(_params(a.network), _params(b.network))
    assert not np.array_equal(a.returns, c.returns)
    assert len(a.returns) == 25 and len(a.losses) == 25  # one replay per episode
    assert a.steps == a.lengths.sum() == a.returns.sum()  # +1 per step on CartPole
    assert a.eval_time_s == 0.0 and a.eval_returns is None  # solved by the training mean
    np.testing.assert_allclose(a.epsilons[:9], [guide_epsilon(e) for e in range(9)])
    assert a.wall_time_s > 0 and isinstance(a.network, QNetwork)
    assert a.config is GUIDE and a.run == run and a.seed == 3 and not a.interrupted


def test_no_run_means_the_default_protocol_of_any_environment():
    # Acrobot, not CartPole: the default protocol names no environment (it once was
    # CartPole-v1's, and refused every other id)
    stop_after_two = lambda episode, returns: episode == 1  # noqa: E731
    result = train_dqn("Acrobot-v1", GUIDE, seed=0, progress=False, callback=stop_after_two)
    assert result.run == DEFAULT_RUN and DEFAULT_RUN.env_id is None
    assert (DEFAULT_RUN.max_steps, DEFAULT_RUN.max_episodes) == (50_000, None)
    assert not DEFAULT_RUN.stop_when_solved
    assert len(result.returns) == 2 and result.stopped_by == "callback"
    assert result.lengths.sum() == result.steps <= 1_000  # Acrobot's episodes: 500 steps at most


def test_solved_by_training_mean_and_early_stop():
    # a 3-episode mean of 12 is within reach of any early agent (seed 0's first returns
    # are 19, 17, 10 on this machine; not asserted: a greedy action may flip elsewhere)
    run = GUIDE_RUN.replace(
        max_episodes=30, solved_threshold=12.0, solved_window=3, stop_when_solved=True
    )
    result = train_dqn("CartPole-v0", GUIDE, seed=0, run=run, progress=False)
    means = [np.mean(result.returns[e - 3 : e]) for e in range(3, len(result.returns) + 1)]
    first = 3 + next(i for i, m in enumerate(means) if m >= 12.0)  # episodes in the first solve
    assert result.solved and result.solved_episode == first
    assert len(result.returns) == first  # stopped there
    assert result.solved_step == result.lengths.sum() == result.steps
    assert result.returns[-3:].mean() >= 12.0 and result.solved_wall_time_s <= result.wall_time_s
    # a threshold it cannot reach in 30 episodes: never solved, runs the whole budget
    never = train_dqn(
        "CartPole-v0", GUIDE, seed=0, run=run.replace(solved_threshold=150.0), progress=False
    )
    assert not never.solved and never.solved_step is None and len(never.returns) == 30
    assert never.solved_wall_time_s is None
    means = [np.mean(never.returns[max(0, e - 2) : e + 1]) for e in range(30)]
    np.testing.assert_allclose(never.running_mean(3), means)


def test_greedy_every_records_the_greedy_score_along_the_run():
    run = TUNED_RUN.replace(max_steps=3_000, stop_when_solved=False, greedy_every=1_000,
                            eval_episodes=20)  # fmt: skip
    result = train_dqn("CartPole-v1", TUNED.replace(hidden=(16,)), seed=0, run=run,
                       progress=False)  # fmt: skip
    ends = np.cumsum(result.lengths)
    # one record at the first episode end past 1 000 and past 2 000 (3 000: mid-episode)
    expected = [int(ends[ends >= k][0]) for k in (1_000, 2_000) if (ends >= k).any()]
    assert result.greedy_means[:, 0].tolist() == expected and len(expected) >= 1
    assert ((0 < result.greedy_means[:, 1]) & (result.greedy_means[:, 1] <= 500)).all()
    assert result.eval_time_s > 0
    # after every episode: the last record is the final network's greedy mean
    every = run.replace(max_steps=None, max_episodes=6, greedy_every=1)
    result = train_dqn("CartPole-v1", TUNED.replace(hidden=(16,)), seed=0, run=every,
                       progress=False)  # fmt: skip
    assert result.greedy_means[:, 0].tolist() == np.cumsum(result.lengths).tolist()
    last = dqn.evaluate(result.network, "CartPole-v1", 20, 1_000_000 + result.steps).mean()
    assert result.greedy_means[-1, 1] == last
    # no greedy_every: no records, no time spent on them
    plain = train_dqn("CartPole-v1", TUNED.replace(hidden=(16,)), seed=0,
                      run=every.replace(greedy_every=None), progress=False)  # fmt: skip
    assert plain.greedy_means.shape == (0, 2) and plain.eval_time_s == 0.0
    assert plain.returns.tolist() == result.returns.tolist()  # records change no training


def test_give_up_after_ends_an_unsolved_run_at_the_episode_that_passes_it():
    config = TUNED.replace(hidden=(16,))
    run = TUNED_RUN.replace(max_steps=5_000, stop_when_solved=False, give_up_after=600)
    never = train_dqn("CartPole-v1", config, seed=0, run=run.replace(solved_threshold=10_000),
                      progress=False)  # fmt: skip
    ends = np.cumsum(never.lengths)
    assert not never.solved and never.stopped_by == "budget"
    assert never.steps == ends[-1] >= 600 > ends[-2]  # the first episode end past 600 steps
    # the same run without giving up: the same episodes up to there, then the whole budget
    whole = train_dqn("CartPole-v1", config, seed=0,
                      run=run.replace(solved_threshold=10_000, give_up_after=None),
                      progress=False)  # fmt: skip
    assert whole.steps == 5_000
    assert whole.returns[: len(never.returns)].tolist() == never.returns.tolist()
    # a run solved before then trains its whole budget (solved: five episodes' mean of 15)
    solved_soon = run.replace(solved_by="train_mean", solved_window=5, solved_threshold=15.0)
    early = train_dqn("CartPole-v1", config, seed=0, run=solved_soon, progress=False)
    assert early.solved and early.solved_step < 600 and early.steps == 5_000


def test_solved_episode_counts_episodes():
    # any return passes a threshold of 1 with a window of 1: solved after the first episode
    run = GUIDE_RUN.replace(max_episodes=5, solved_threshold=1.0, solved_window=1)
    kept_on = train_dqn("CartPole-v0", GUIDE, seed=0, run=run, progress=False)
    assert kept_on.solved_episode == 1 and kept_on.solved_step == kept_on.lengths[0]
    assert len(kept_on.returns) == 5  # not stop_when_solved: the whole budget
    assert kept_on.solved_wall_time_s < kept_on.wall_time_s
    stopped = train_dqn(
        "CartPole-v0", GUIDE, seed=0, run=run.replace(stop_when_solved=True), progress=False
    )
    assert stopped.solved_episode == 1 and len(stopped.returns) == 1
    assert stopped.returns[0] == kept_on.returns[0]


def test_greedy_eval_solve_check():
    # a threshold so low any greedy policy passes it: solved after the first episode
    run = TUNED_RUN.replace(max_steps=2000, solved_threshold=5.0, eval_episodes=10)
    result = train_dqn("CartPole-v1", TUNED, seed=0, run=run, progress=False)
    assert result.solved_episode == 1 and len(result.returns) == 1
    assert result.solved_step == result.steps == result.lengths[0]
    assert result.eval_returns.shape == (10,) and result.eval_returns.mean() >= 5.0
    # the check's time is counted, and is part of the run's time
    assert 0.0 < result.eval_time_s < result.solved_wall_time_s <= result.wall_time_s


def test_greedy_eval_is_tried_from_eval_trigger(monkeypatch):
    tried = []
    real = dqn_run.evaluate

    def spy(network, env, episodes, seed, stop_below=None):
        tried.append(seed - 10_000)  # the check of episode e runs from seed 10 000 + e
        assert isinstance(network, QNetwork) and env == "CartPole-v1"
        assert episodes == 5 and stop_below == 475.0  # the env's threshold, stopping early
        return real(network, env, episodes, seed, stop_below)

    monkeypatch.setattr(dqn_run, "evaluate", spy)  # what the solved check calls
    base = TUNED_RUN.replace(max_steps=600, eval_episodes=5)
    # an agent this new never reaches 475 in training: with the default trigger
    # (the threshold) no evaluation runs
    plain = train_dqn("CartPole-v1", TUNED, seed=0, run=base, progress=False)
    assert tried == [] and plain.eval_returns is None and plain.eval_time_s == 0.0
    # from a return of 20: after exactly the episodes that reached 20
    low = train_dqn(
        "CartPole-v1", TUNED, seed=0, run=base.replace(eval_trigger=20.0), progress=False
    )
    reached = [e for e, r in enumerate(low.returns) if r >= 20]
    assert 0 < len(reached) < len(low.returns) and tried == reached
    assert low.eval_returns.shape == (5,) and low.eval_time_s > 0.0 and not low.solved
    # the evaluations change nothing in training: the same episodes, the same losses
    assert np.array_equal(low.returns, plain.returns)
    assert np.array_equal(low.losses, plain.losses)
    # the training mean never evaluates, whatever the trigger
    tried.clear()
    mean = base.replace(solved_by="train_mean", eval_trigger=1.0, solved_window=2)
    train_dqn("CartPole-v1", TUNED, seed=0, run=mean, progress=False)
    assert tried == []


def test_callback_can_stop_and_ctrl_c_returns_what_was_learnt():
    seen = []
    result = train_dqn(
        "CartPole-v0",
        GUIDE,
        seed=0,
        run=GUIDE_RUN.replace(max_episodes=50),
        progress=False,
        callback=lambda e, r: seen.append((e, len(r))) or e == 4,
    )
    assert seen == [(e, e + 1) for e in range(5)] and len(result.returns) == 5
    assert not result.interrupted

    def interrupt(episode, returns):
        if episode == 2:
            raise KeyboardInterrupt

    torch.set_num_threads(2)  # train_dqn runs on one thread, then restores this
    result = train_dqn(
        "CartPole-v0", GUIDE, seed=0, run=GUIDE_RUN, progress=False, callback=interrupt
    )
    assert result.interrupted and len(result.returns) == 3 and len(result.losses) == 3
    assert result.stopped_by == "interrupted"
    assert torch.get_num_threads() == 2


# --- checkpoints ---------------------------------------------------------------


def test_checkpoint_round_trip(tmp_path):
    cfg = TUNED.replace(
        hidden=(16, 8), activation="elu", output_activation="tanh", train_every=Episodes(2),
        target_update_every=Steps(7), epsilon=GuideEpsilon(0.9, 0.05, 0.5),
    )  # fmt: skip
    run = TUNED_RUN.replace(max_steps=1234, eval_trigger=300.0)
    net = make_network(4, 2, cfg, seed=0)
    path = tmp_path / "agent.pt"
    save_checkpoint(path, net, cfg, run)
    loaded, loaded_cfg, loaded_run = load_checkpoint(path)
    assert loaded_cfg == cfg and loaded_run == run
    assert isinstance(loaded_cfg.hidden, tuple) and type(loaded) is QNetwork
    assert loaded_cfg.train_every == Episodes(2) and loaded_cfg.epsilon == cfg.epsilon
    assert loaded.architecture() == net.architecture()
    x = torch.randn(5, 4, generator=torch.Generator().manual_seed(0))
    assert torch.equal(loaded(x), net(x))
    # only tensors, strings, numbers, lists and dicts: torch's safe loader reads it
    data = torch.load(path, weights_only=True)
    assert data["format"] == "tutorial_lib.dqn/3"
    assert data["config"] == config_to_dict(cfg) and data["run"] == config_to_dict(run)
    assert data["config"]["train_every"] == {"kind": "Episodes", "n": 2}
    # without a run: the default RunConfig
    save_checkpoint(path, make_network(4, 2, GUIDE, seed=0), GUIDE)
    _, guide, default_run = load_checkpoint(path)
    assert guide == GUIDE and default_run == DEFAULT_RUN
    # a network saved with another network's config would be a file that lies
    with pytest.raises(ArgumentError, match="network is not the network of config"):
        save_checkpoint(path, net, GUIDE)


def test_checkpoint_of_a_trained_network(tmp_path):
    run = GUIDE_RUN.replace(max_episodes=3)
    result = train_dqn("CartPole-v0", GUIDE, seed=0, run=run, progress=False)
    path = tmp_path / "trained.pt"
    save_checkpoint(path, result.network, result.config, result.run)
    loaded, cfg, loaded_run = load_checkpoint(path)
    assert (cfg, loaded_run) == (GUIDE, run)
    assert _same(_params(loaded), _params(result.network))


def _saved(tmp_path):
    """A good checkpoint's path and what torch reads from it."""
    path = tmp_path / "agent.pt"
    save_checkpoint(path, make_network(4, 2, GUIDE, seed=0), GUIDE)
    return path, torch.load(path, weights_only=True)


def test_checkpoint_of_an_older_format_says_to_train_again(tmp_path):
    """A file of format /2 (the configs had train_unit, epsilon_end, ...) is refused by its tag."""
    net = make_network(4, 2, GUIDE, seed=0)
    path = tmp_path / "old.pt"
    old_config = {
        "hidden": [24, 48], "activation": "tanh", "output_activation": None, "loss": "mse",
        "lr": 0.01, "lr_decay": 0.01, "gamma": 1.0, "batch_size": 64,
        "buffer_capacity": 100_000, "learning_starts": 1, "train_unit": "episode",
        "train_every": 1, "target_update_every": 0, "double_dqn": False, "n_step": 1,
        "max_grad_norm": None, "epsilon_schedule": "guide", "epsilon_end": 0.01,
        "epsilon_decay": 0.995, "exploration_steps": 10_000, "truncation_is_terminal": True,
    }  # fmt: skip
    for old in ("tutorial_lib.dqn/2", "tutorial_lib.dqn/1"):
        torch.save(
            {
                "format": old,
                "architecture": net.architecture(),
                "config": old_config,
                "run": config_to_dict(RunConfig()),
                "state_dict": net.state_dict(),
            },
            path,
        )
        message = rf"format 'tutorial_lib.dqn/3' \(found '{old}'\); train it again"
        with pytest.raises(CheckpointError, match=message):
            load_checkpoint(path)


def test_checkpoint_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.pt")
    # a damaged file: bytes that are not a checkpoint, or a good one cut in half
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable DQN checkpoint.*or it is damaged"):
        load_checkpoint(bad)
    path, _ = _saved(tmp_path)
    whole = path.read_bytes()
    bad.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(CheckpointError, match="not a readable DQN checkpoint.*or it is damaged"):
        load_checkpoint(bad)
    # a Q-table checkpoint is no DQN checkpoint
    table = tmp_path / "table.npz"
    discretizer = qtable.Discretizer(low=[-1.0], high=[1.0], bins=[4])
    qtable.save_checkpoint(table, np.zeros((4, 2)), discretizer, "CartPole-v1")
    with pytest.raises(CheckpointError, match="not a readable DQN checkpoint"):
        load_checkpoint(table)
    # something torch can read but that is not ours
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(CheckpointError, match=r"not a tutorial_lib DQN checkpoint.*found None"):
        load_checkpoint(other)
    torch.save([1, 2, 3], other)
    with pytest.raises(CheckpointError, match="not a tutorial_lib DQN checkpoint"):
        load_checkpoint(other)
    # both are ValueErrors too, for code that catches those
    assert issubclass(CheckpointError, ValueError) and issubclass(ArgumentError, ValueError)


def test_checkpoint_of_another_architecture_or_with_damaged_configs(tmp_path):
    path, data = _saved(tmp_path)
    # weights of another architecture than the one recorded
    for architecture in ({**data["architecture"], "hidden": [32, 48]},
                         {**data["architecture"], "obs_dim": 6}):  # fmt: skip
        torch.save({**data, "architecture": architecture}, path)
        with pytest.raises(CheckpointError, match="do not fit the recorded architecture"):
            load_checkpoint(path)
    tuned = make_network(4, 2, TUNED, seed=0).state_dict()  # 128-128 relu
    torch.save({**data, "state_dict": tuned}, path)
    with pytest.raises(CheckpointError, match="do not fit the recorded architecture"):
        load_checkpoint(path)
    no_weights = {k: v for k, v in data.items() if k != "state_dict"}
    torch.save(no_weights, path)
    with pytest.raises(CheckpointError, match="do not fit the recorded architecture"):
        load_checkpoint(path)
    # configs that no longer make a config: each message says the configs are damaged, and why
    for config, why in [
        ({**data["config"], "train_every": 1}, "train_every must be Steps or Episodes"),
        ({**data["config"], "epsilon": {"kind": "CosineEpsilon"}}, "CosineEpsilon"),
        ({**data["config"], "train_unit": "episode"}, "train_unit"),
        ({k: v for k, v in data["config"].items() if k != "hidden"}, "hidden"),
    ]:
        torch.save({**data, "config": config}, path)
        with pytest.raises(CheckpointError, match=f"its configs are damaged: .*{why}"):
            load_checkpoint(path)
    torch.save({k: v for k, v in data.items() if k != "run"}, path)
    with pytest.raises(CheckpointError, match="its configs are damaged"):
        load_checkpoint(path)


def test_checkpoint_whose_weights_are_no_dict_is_a_checkpoint_error(tmp_path):
    path, data = _saved(tmp_path)
    torch.save({**data, "state_dict": [1, 2, 3]}, path)
    with pytest.raises(CheckpointError, match="do not fit the recorded architecture"):
        load_checkpoint(path)


def test_save_checkpoint_refuses_what_it_cannot_store(tmp_path):
    path = tmp_path / "agent.pt"
    net = make_network(4, 2, GUIDE, seed=0)
    with pytest.raises(ArgumentError, match="network must be a QNetwork, got Linear"):
        save_checkpoint(path, torch.nn.Linear(2, 2), GUIDE)
    with pytest.raises(ArgumentError, match="config must be a DQNConfig, got RunConfig"):
        save_checkpoint(path, net, GUIDE_RUN)
    with pytest.raises(ArgumentError, match="run must be a RunConfig or None, got DQNConfig"):
        save_checkpoint(path, net, GUIDE, TUNED)
    assert not path.exists()


def test_bellman_target_is_what_the_replay_uses():
    # guards the link between the Bellman update's function and the DQN's replay
    net = make_network(4, 2, GUIDE, seed=0)
    batch = _fixed_batch(seed=5)
    with torch.no_grad():
        expected = bellman_target(batch.rewards, net(batch.next_obs), batch.terminated, 0.95)
    assert torch.equal(dqn_targets(batch, net, 0.95), expected)
    assert math.isclose(float(expected[0]), float(dqn_targets(batch, net, 0.95)[0]))


def test_every_public_name_is_importable_from_dqn():
    """The modules beside dqn are its parts: a reader imports everything from one place."""
    from tutorial_lib import dqn_config, dqn_network, dqn_presets, replay

    for name in dqn.__all__:
        assert hasattr(dqn, name), name
    for module in (dqn_config, dqn_presets, dqn_network, replay):
        for name in set(module.__all__) & set(dqn.__all__):
            assert getattr(dqn, name) is getattr(module, name), name
    assert dqn.evaluate is dqn_run.evaluate and dqn.TrainResult is dqn_run.TrainResult
