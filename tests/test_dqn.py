"""Tests of tutorial_lib.dqn (Chapter 4): network, memory, targets, training, checkpoints."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn import (
    GUIDE,
    TUNED,
    Batch,
    DQNConfig,
    QNetwork,
    ReplayBuffer,
    dqn_targets,
    evaluate,
    guide_epsilon,
    guide_replay_targets,
    linear_epsilon,
    load_checkpoint,
    make_network,
    replay_step,
    save_checkpoint,
    train_dqn,
)

# The guide's CartPole-v0 is deprecated in Gymnasium; the warning is expected here.
pytestmark = pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date")


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Tiny networks: one thread is faster and avoids stalls on a busy machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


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
    assert q.shape == (100, 3) and (q >= 0).all()


@pytest.mark.parametrize(
    "activation, output", [("tanh", None), ("relu", "relu"), ("sigmoid", "linear"), ("elu", "tanh")]
)
def test_qnetwork_fast_forward_is_exactly_its_layers(activation, output):
    # forward skips nn.Module's call machinery; it must compute what self.layers does
    net = QNetwork(4, 2, (24, 48), activation, output)
    x = torch.randn(64, 4, generator=torch.Generator().manual_seed(0))
    assert torch.equal(net(x), net.layers(x))
    net(x).sum().backward()
    grads = [p.grad.clone() for p in net.parameters()]
    net.zero_grad()
    net.layers(x).sum().backward()
    assert all(torch.equal(g, p.grad) for g, p in zip(grads, net.parameters(), strict=True))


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


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"obs_dim": 0}, "obs_dim"),
        ({"n_actions": -1}, "n_actions"),
        ({"activation": "gelu"}, "activation"),
    ],
)
def test_qnetwork_bad_arguments_name_the_argument(kwargs, name):
    args = {"obs_dim": 4, "n_actions": 2, **kwargs}
    with pytest.raises(ValueError, match=name):
        QNetwork(**args)


# --- the replay buffer ---------------------------------------------------------


def test_replay_buffer_wraps_around_keeping_the_newest():
    buf = ReplayBuffer(capacity=5, obs_dim=2)
    for i in range(8):
        buf.add([i, -i], i % 2, float(i), [i + 1, -i - 1], i == 7)
    assert len(buf) == 5
    # slots 0..4 now hold transitions 5, 6, 7, 3, 4
    assert buf.rewards.tolist() == [5.0, 6.0, 7.0, 3.0, 4.0]
    assert buf.obs[:, 0].tolist() == [5, 6, 7, 3, 4]
    assert buf.next_obs[2].tolist() == [8, -8] and bool(buf.terminated[2])
    batch = buf.sample(200, np.random.default_rng(0))
    assert set(batch.rewards.tolist()) == {3.0, 4.0, 5.0, 6.0, 7.0}
    # every sampled transition is internally consistent
    assert torch.equal(batch.obs[:, 0], batch.rewards)
    assert torch.equal(batch.next_obs[:, 0], batch.rewards + 1)


def test_replay_buffer_sample_is_seeded_and_typed():
    buf = ReplayBuffer(100, 4)
    rng = np.random.default_rng(3)
    for _ in range(100):
        buf.add(rng.random(4), int(rng.integers(2)), 1.0, rng.random(4), False)
    a = buf.sample(32, np.random.default_rng(9))
    b = buf.sample(32, np.random.default_rng(9))
    assert torch.equal(a.obs, b.obs) and torch.equal(a.actions, b.actions)
    assert a.obs.shape == (32, 4) and a.obs.dtype == torch.float32
    assert a.actions.dtype == torch.int64 and a.terminated.dtype == torch.bool


def test_replay_buffer_bad_input():
    buf = ReplayBuffer(10, 4)
    with pytest.raises(ValueError, match="obs and next_obs must have shape"):
        buf.add(np.zeros(3), 0, 1.0, np.zeros(4), False)
    with pytest.raises(ValueError, match="empty ReplayBuffer"):
        buf.sample(2, np.random.default_rng(0))
    buf.add(np.zeros(4), 0, 1.0, np.zeros(4), False)
    with pytest.raises(ValueError, match="batch_size"):
        buf.sample(0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, 4)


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


# --- the config ----------------------------------------------------------------


def test_presets_hold_the_guides_and_the_tuned_recipes():
    assert (GUIDE.env_id, GUIDE.hidden, GUIDE.activation, GUIDE.output_activation) == (
        "CartPole-v0",
        (24, 48),
        "tanh",
        None,
    )
    assert (GUIDE.lr, GUIDE.lr_decay, GUIDE.gamma, GUIDE.batch_size) == (0.01, 0.01, 1.0, 64)
    assert GUIDE.buffer_capacity == 100_000 and GUIDE.train_unit == "episode"
    assert GUIDE.target_update_every == 0 and GUIDE.loss == "mse"
    assert (GUIDE.epsilon_start, GUIDE.epsilon_end, GUIDE.epsilon_decay) == (1.0, 0.01, 0.995)
    assert TUNED.env_id == "CartPole-v1" and TUNED.loss == "huber" and not TUNED.double_dqn
    assert TUNED.target_update_every > 0 and TUNED.max_grad_norm is not None
    assert TUNED.n_step == 3 and GUIDE.n_step == 1
    assert TUNED.epsilon_schedule == "linear" and TUNED.train_unit == "step"
    with pytest.raises(dataclasses_frozen_error()):
        GUIDE.lr = 1.0


def dataclasses_frozen_error():
    import dataclasses

    return dataclasses.FrozenInstanceError


@pytest.mark.parametrize(
    "change, name",
    [
        ({"batch_size": 200, "buffer_capacity": 100}, "batch_size"),
        ({"gamma": 1.5}, "gamma"),
        ({"gamma": -0.1}, "gamma"),
        ({"lr": 0.0}, "lr"),
        ({"tau": 0.0}, "tau"),
        ({"epsilon_end": 2.0}, "epsilon_end"),
        ({"loss": "l1"}, "loss"),
        ({"activation": "swish"}, "activation"),
        ({"hidden": (24, 0)}, "hidden"),
        ({"train_unit": "minute"}, "train_unit"),
        ({"max_episodes": None, "max_steps": None}, "max_episodes"),
        ({"max_steps": 0}, "max_steps"),
        ({"n_step": 0}, "n_step"),
    ],
)
def test_bad_config_values_name_the_field(change, name):
    with pytest.raises(ValueError, match=name):
        DQNConfig(**change)


# --- environments --------------------------------------------------------------


def test_train_rejects_non_discrete_actions_and_non_flat_observations():
    with pytest.raises(ValueError, match="Discrete action space"):
        train_dqn("Pendulum-v1", GUIDE.replace(max_episodes=1), seed=0, progress=False)

    class ImageEnv(gym.Env):
        observation_space = gym.spaces.Box(0, 1, shape=(8, 8), dtype=np.float32)
        action_space = gym.spaces.Discrete(2)

    with pytest.raises(ValueError, match="flat Box"):
        train_dqn(ImageEnv(), GUIDE.replace(max_episodes=1), seed=0, progress=False)
    with pytest.raises(ValueError, match="env_id_or_env"):
        train_dqn(42, GUIDE, seed=0, progress=False)
    with pytest.raises(ValueError, match="config"):
        train_dqn("CartPole-v1", {"lr": 0.1}, seed=0, progress=False)


class _Corridor(gym.Env):
    """Walk right along 4 cells for reward 1 at the end; a time limit of 6 steps.

    The episode only ever ends by truncation, like the swing of Chapter 5.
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


def test_truncation_bootstraps_unless_told_otherwise(monkeypatch):
    """Time-limit ends are stored as not terminated (the future goes on)."""
    import tutorial_lib.dqn as dqn

    stored = []
    original_add = dqn.ReplayBuffer.add

    def spy(self, obs, action, reward, next_obs, terminated):
        stored.append(bool(terminated))
        original_add(self, obs, action, reward, next_obs, terminated)

    monkeypatch.setattr(dqn.ReplayBuffer, "add", spy)
    cfg = DQNConfig(env_id=None, hidden=(8,), max_episodes=3, learning_starts=4)
    result = train_dqn(_Corridor(), cfg, seed=0, progress=False)
    assert result.lengths.tolist() == [6, 6, 6] and not any(stored)
    stored.clear()
    train_dqn(_Corridor(), cfg.replace(truncation_is_terminal=True), seed=0, progress=False)
    assert stored == ([False] * 5 + [True]) * 3


def test_n_step_queue_sums_n_discounted_rewards():
    from tutorial_lib.dqn import NStepQueue

    queue = NStepQueue(3, gamma=0.5)
    out = [queue.push(t, t % 2, float(t + 1), t + 1, False) for t in range(4)]
    # nothing for two steps, then the transition of step t with rewards t+1, t+2, t+3
    assert out[0] == [] and out[1] == []
    assert out[2] == [(0, 0, 1 + 0.5 * 2 + 0.25 * 3, 3, False)]
    assert out[3] == [(1, 1, 2 + 0.5 * 3 + 0.25 * 4, 4, False)]
    assert [t for t, _, _ in queue.waiting] == [2, 3]


def test_n_step_queue_at_an_ending_and_at_a_time_limit():
    from tutorial_lib.dqn import NStepQueue

    queue = NStepQueue(3, gamma=0.5)
    assert queue.push("a", 0, 1.0, "b", False) == []
    assert queue.push("b", 1, 2.0, "c", False) == []
    # terminated after 3 steps: the full one, then two shorter ones, all cut
    assert queue.push("c", 0, 4.0, "end", True) == [
        ("a", 0, 1 + 0.5 * 2 + 0.25 * 4, "end", True),
        ("b", 1, 2 + 0.5 * 4, "end", True),
        ("c", 0, 4.0, "end", True),
    ]
    # truncated: the complete transition comes out, the waiting ones are dropped
    for t in range(2):
        queue.push(t, 0, 1.0, t + 1, False)
    assert queue.push(2, 0, 1.0, 3, False, truncated=True) == [(0, 0, 1.75, 3, False)]
    assert len(queue.waiting) == 0
    assert queue.push(9, 1, 1.0, 10, False) == []  # a fresh episode starts empty
    # n = 1: each step comes out as it went in
    one = NStepQueue(1, gamma=0.9)
    assert one.push("s", 1, 2.5, "t", False) == [("s", 1, 2.5, "t", False)]
    with pytest.raises(ValueError, match="n "):
        NStepQueue(0, gamma=0.9)
    with pytest.raises(ValueError, match="gamma"):
        NStepQueue(2, gamma=1.5)


def test_n_step_training_stores_n_step_returns_and_bootstraps_with_gamma_n(monkeypatch):
    import tutorial_lib.dqn as dqn

    stored, gammas, actions = [], [], []
    original_add, original_targets = dqn.ReplayBuffer.add, dqn.dqn_targets

    def spy_add(self, obs, action, reward, next_obs, terminated):
        stored.append((float(reward), bool(terminated)))
        original_add(self, obs, action, reward, next_obs, terminated)

    def spy_targets(batch, target_network, gamma, online_network=None):
        gammas.append(gamma)
        return original_targets(batch, target_network, gamma, online_network)

    class Recorded(_Corridor):
        def step(self, action):
            actions.append(int(action))
            return super().step(action)

    monkeypatch.setattr(dqn.ReplayBuffer, "add", spy_add)
    monkeypatch.setattr(dqn, "dqn_targets", spy_targets)
    cfg = DQNConfig(env_id=None, hidden=(8,), max_episodes=2, learning_starts=2, n_step=3,
                    gamma=0.5)  # fmt: skip
    result = train_dqn(Recorded(), cfg, seed=0, progress=False)
    # 6-step episodes cut by the time limit: 4 complete 3-step transitions each,
    # the last 2 steps dropped. The reward of a step is its action (1 = right).
    assert result.lengths.tolist() == [6, 6] and len(actions) == 12
    expected = [
        a[t] + 0.5 * a[t + 1] + 0.25 * a[t + 2]
        for a in (actions[:6], actions[6:])
        for t in range(4)
    ]
    assert [r for r, _ in stored] == expected and not any(term for _, term in stored)
    assert len(set(actions)) == 2  # both actions were taken, so the sums really vary
    assert gammas and set(gammas) == {0.5**3}


def test_step_budget_and_custom_env_instance():
    cfg = DQNConfig(env_id=None, hidden=(8,), max_episodes=None, max_steps=40, learning_starts=8)
    result = train_dqn(_Corridor(), cfg, seed=1, progress=False)
    assert result.steps == 40
    assert len(result.returns) == 6  # 6 full episodes of 6 steps; the 7th was cut at step 40
    assert len(result.losses) == 40 - 8 + 1  # one update per step from the 8th on
    assert result.solved_episode is None  # no threshold for this env


# --- training ------------------------------------------------------------------


def test_train_is_reproducible_and_seed_dependent():
    cfg = GUIDE.replace(max_episodes=25)
    a = train_dqn("CartPole-v0", cfg, seed=3, progress=False)
    b = train_dqn("CartPole-v0", cfg, seed=3, progress=False)
    c = train_dqn("CartPole-v0", cfg, seed=4, progress=False)
    assert np.array_equal(a.returns, b.returns) and np.array_equal(a.losses, b.losses)
    assert not np.array_equal(a.returns, c.returns)
    assert len(a.returns) == 25 and len(a.losses) == 25  # one replay per episode
    assert a.steps == a.lengths.sum() == a.returns.sum()  # +1 per step on CartPole
    assert a.eval_time_s == 0.0  # the guide's solved check is the training mean: no evaluation
    np.testing.assert_allclose(a.epsilons[:9], [guide_epsilon(e) for e in range(9)])
    assert a.wall_time_s > 0 and a.network is not None


def test_solved_by_training_mean_and_early_stop():
    # a 3-episode mean of 12 is within reach of any early agent (seed 0's first returns
    # are 19, 17, 10 on this machine; not asserted: a greedy action may flip elsewhere)
    cfg = GUIDE.replace(
        max_episodes=30, solved_threshold=12.0, solved_window=3, stop_when_solved=True
    )
    result = train_dqn("CartPole-v0", cfg, seed=0, progress=False)
    means = [np.mean(result.returns[e - 2 : e + 1]) for e in range(2, len(result.returns))]
    first = 2 + next(i for i, m in enumerate(means) if m >= 12.0)  # the first full window
    assert result.solved and result.solved_episode == first
    assert len(result.returns) == first + 1  # stopped there
    assert result.solved_step == result.lengths.sum()
    assert result.returns.mean() >= 12.0 and result.solved_wall_time_s <= result.wall_time_s
    # a threshold it cannot reach in 30 episodes: never solved, runs the whole budget
    never = train_dqn("CartPole-v0", cfg.replace(solved_threshold=150.0), seed=0, progress=False)
    assert not never.solved and never.solved_step is None and len(never.returns) == 30
    means = [np.mean(never.returns[max(0, e - 2) : e + 1]) for e in range(30)]
    np.testing.assert_allclose(never.running_mean(3), means)


def test_greedy_eval_solve_check():
    # a threshold so low any greedy policy passes it: solved on the first episode
    cfg = TUNED.replace(max_steps=2000, solved_threshold=5.0, eval_episodes=10)
    result = train_dqn("CartPole-v1", cfg, seed=0, progress=False)
    assert result.solved_episode == 0 and len(result.returns) == 1
    assert result.eval_returns.shape == (10,) and result.eval_returns.mean() >= 5.0
    # the check's time is counted, and is part of the run's time
    assert 0.0 < result.eval_time_s < result.solved_wall_time_s <= result.wall_time_s


def test_greedy_eval_is_tried_from_eval_trigger(monkeypatch):
    from tutorial_lib import dqn

    tried = []
    real = dqn._greedy_check

    def spy(network, env, config, episode, threshold):
        tried.append(episode)
        return real(network, env, config, episode, threshold)

    monkeypatch.setattr(dqn, "_greedy_check", spy)
    base = TUNED.replace(max_steps=600, eval_episodes=5)
    # an agent this new never reaches 475 in training: with the default trigger
    # (the threshold) no evaluation runs
    plain = train_dqn("CartPole-v1", base, seed=0, progress=False)
    assert tried == [] and plain.eval_returns is None and plain.eval_time_s == 0.0
    # from a return of 20: after exactly the episodes that reached 20
    low = train_dqn("CartPole-v1", base.replace(eval_trigger=20.0), seed=0, progress=False)
    reached = [e for e, r in enumerate(low.returns) if r >= 20]
    assert 0 < len(reached) < len(low.returns) and tried == reached
    assert low.eval_returns.shape == (5,) and low.eval_time_s > 0.0 and not low.solved
    # the evaluations change nothing in training: the same episodes, the same losses
    assert np.array_equal(low.returns, plain.returns)
    assert np.array_equal(low.losses, plain.losses)
    with pytest.raises(ValueError, match="eval_trigger"):
        TUNED.replace(eval_trigger=float("nan"))


def test_callback_can_stop_and_ctrl_c_returns_what_was_learnt():
    seen = []
    result = train_dqn(
        "CartPole-v0",
        GUIDE.replace(max_episodes=50),
        seed=0,
        progress=False,
        callback=lambda e, r: seen.append(e) or e == 4,
    )
    assert seen == [0, 1, 2, 3, 4] and len(result.returns) == 5 and not result.interrupted

    def interrupt(episode, returns):
        if episode == 2:
            raise KeyboardInterrupt

    torch.set_num_threads(2)  # train_dqn runs on one thread, then restores this
    result = train_dqn("CartPole-v0", GUIDE, seed=0, progress=False, callback=interrupt)
    assert result.interrupted and len(result.returns) == 3
    assert torch.get_num_threads() == 2


def test_evaluate_greedy_returns():
    net = make_network(4, 2, GUIDE, seed=0)
    env = gym.make("CartPole-v1")
    a = evaluate(net, env, episodes=3, seed=7)
    b = evaluate(net, env, episodes=3, seed=7)
    assert a.shape == (3,) and np.array_equal(a, b) and (a >= 1).all() and (a <= 500).all()
    # by hand for episode 0
    obs, _ = env.reset(seed=7)
    total, done = 0.0, False
    while not done:
        with torch.no_grad():
            action = int(net(torch.as_tensor(obs)[None]).argmax())
        obs, r, term, trunc, _ = env.step(action)
        total, done = total + r, term or trunc
    assert a[0] == total
    fast = evaluate(net, "CartPole-v1", episodes=20, seed=0)  # the vectorised path
    assert fast.shape == (20,) and (fast >= 1).all() and (fast <= 500).all()
    with pytest.raises(ValueError, match="episodes"):
        evaluate(net, env, episodes=0, seed=0)


def test_evaluate_stops_a_check_that_cannot_pass():
    net = make_network(4, 2, GUIDE, seed=0)  # untrained: short episodes
    full = evaluate(net, "CartPole-v1", episodes=50, seed=3)
    cut = evaluate(net, "CartPole-v1", episodes=50, seed=3, stop_below=475.0)
    # the same episodes, stopped once the mean could no longer reach 475
    assert full.mean() < 475 and cut.mean() < 475
    assert (cut <= full).all() and cut.sum() < full.sum()
    assert ((cut == full) | (cut < 500)).all()
    # a bar it can pass: nothing is cut
    assert np.array_equal(evaluate(net, "CartPole-v1", 50, seed=3, stop_below=5.0), full)
    # the bound is exact: with the mean itself as the bar, it never stops early
    assert np.array_equal(evaluate(net, "CartPole-v1", 50, seed=3, stop_below=full.mean()), full)


def _gymnasium_vector_returns(net, env_id, episodes, seed):
    """The greedy returns, the plain way: Gymnasium's CartPoleVectorEnv and torch."""
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    venv = CartPoleVectorEnv(episodes, max_episode_steps=gym.spec(env_id).max_episode_steps)
    obs, _ = venv.reset(seed=seed)
    returns, running = np.zeros(episodes), np.ones(episodes, dtype=bool)
    while running.any():
        with torch.no_grad():
            actions = net(torch.from_numpy(obs)).argmax(dim=1).numpy()
        obs, reward, terminated, truncated, _ = venv.step(actions)
        returns += reward * running
        running &= ~(terminated | truncated)
    return returns


def test_evaluate_on_a_cartpole_id_is_gymnasiums_vector_env():
    # a linear policy that balances for a while: push towards where the pole
    # falls, against the cart's drift; some episodes fail, some reach the limit
    net = QNetwork(4, 2, hidden=())
    w = torch.tensor([-0.1, -0.1, 1.0, 0.3])
    with torch.no_grad():
        net.layers[0].weight.copy_(torch.stack([-w, w]))
        net.layers[0].bias.zero_()
    expected = _gymnasium_vector_returns(net, "CartPole-v1", 30, seed=5)
    assert 0 < (expected == 500).sum() < 30 and expected.min() < 200
    assert np.array_equal(evaluate(net, "CartPole-v1", 30, seed=5), expected)
    # CartPole-v0: the same start states, cut at 200 steps
    assert np.array_equal(evaluate(net, "CartPole-v0", 30, seed=5), np.minimum(expected, 200))
    # any module from observations to Q-values
    assert np.array_equal(evaluate(net.layers, "CartPole-v1", 30, seed=5), expected)


# --- checkpoints ---------------------------------------------------------------


def test_checkpoint_round_trip(tmp_path):
    cfg = TUNED.replace(hidden=(16, 8))
    net = make_network(4, 2, cfg, seed=0)
    path = tmp_path / "agent.pt"
    save_checkpoint(path, net, cfg)
    loaded, loaded_cfg = load_checkpoint(path)
    assert loaded_cfg == cfg
    x = torch.randn(5, 4)
    torch.testing.assert_close(loaded(x), net(x), rtol=0, atol=0)


def test_checkpoint_errors(tmp_path):
    net = make_network(4, 2, GUIDE, seed=0)
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"this is not a checkpoint")
    with pytest.raises(ValueError, match="not a readable DQN checkpoint"):
        load_checkpoint(bad)
    # a file whose weights belong to another architecture
    path = tmp_path / "agent.pt"
    save_checkpoint(path, net, GUIDE)
    data = torch.load(path, weights_only=True)
    data["architecture"]["hidden"] = [32, 48]
    torch.save(data, path)
    with pytest.raises(ValueError, match="do not fit the recorded architecture"):
        load_checkpoint(path)
    # something torch can read but that is not ours
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ValueError, match="not a tutorial_lib DQN checkpoint"):
        load_checkpoint(other)
    with pytest.raises(ValueError, match="network"):
        save_checkpoint(path, torch.nn.Linear(2, 2), GUIDE)


def test_bellman_target_is_what_the_replay_uses():
    # guards the link between Chapter 3's function and this chapter's replay
    net = make_network(4, 2, GUIDE, seed=0)
    batch = _fixed_batch(seed=5)
    with torch.no_grad():
        expected = bellman_target(batch.rewards, net(batch.next_obs), batch.terminated, 0.95)
    assert torch.equal(dqn_targets(batch, net, 0.95), expected)
    assert math.isclose(float(expected[0]), float(dqn_targets(batch, net, 0.95)[0]))


@pytest.mark.parametrize(
    "activation, output",
    [("tanh", None), ("relu", None), ("sigmoid", "tanh"), ("elu", "sigmoid"), ("linear", "elu")],
)
def test_act_is_the_argmax_of_forward(activation, output):
    torch.manual_seed(0)
    net = QNetwork(6, 5, hidden=(16, 8), activation=activation, output_activation=output)
    with torch.no_grad():
        for p in net.parameters():  # large weights, so that every action wins somewhere
            p.normal_()
    obs = np.random.default_rng(0).normal(size=(200, 6)).astype(np.float32)
    with torch.no_grad():
        q = net(torch.from_numpy(obs))
    expected = q.argmax(dim=1).numpy()
    assert [net.act(o) for o in obs] == expected.tolist()
    assert len(set(expected.tolist())) > 1  # the check covers more than one action
    # act reads the live weights: after an in-place change it follows
    last = [m for m in net.layers if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0, 0, 0, 5.0, 0]))
    assert net.act(obs[0]) == 3
    with pytest.raises(ValueError, match=r"obs must have shape \(6,\)"):
        net.act(np.zeros(4))


def test_clip_gradient_norm_matches_torch():
    from tutorial_lib.dqn import clip_gradient_norm

    for max_norm in (0.05, 1e6):  # clipped, and left alone
        a = QNetwork(4, 2, hidden=(8,))
        b = QNetwork(4, 2, hidden=(8,))
        b.load_state_dict(a.state_dict())
        x = torch.randn(16, 4, generator=torch.Generator().manual_seed(1))
        for net in (a, b):
            net(x).pow(2).sum().backward()
        norm = clip_gradient_norm(a.parameters(), max_norm)
        torch_norm = torch.nn.utils.clip_grad_norm_(b.parameters(), max_norm)
        assert norm == pytest.approx(float(torch_norm), rel=1e-6)
        for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
            torch.testing.assert_close(pa.grad, pb.grad, rtol=1e-6, atol=1e-8)
        total = torch.linalg.vector_norm(torch.cat([p.grad.flatten() for p in a.parameters()]))
        assert float(total) == pytest.approx(min(norm, max_norm), rel=1e-4)


def test_network_pickles_and_acts_the_same():
    import pickle

    net = QNetwork(4, 2, hidden=(8, 8), activation="elu")
    copy = pickle.loads(pickle.dumps(net))
    obs = np.array([0.1, -0.2, 0.03, 0.4], dtype=np.float32)
    assert copy.act(obs) == net.act(obs)
    torch.testing.assert_close(copy(torch.from_numpy(obs)[None]), net(torch.from_numpy(obs)[None]))


def test_lean_adam_is_torch_fused_adam_bit_for_bit():
    from tutorial_lib.dqn import LeanAdam

    a = QNetwork(4, 3, hidden=(16, 8), activation="relu")
    b = QNetwork(4, 3, hidden=(16, 8), activation="relu")
    b.load_state_dict(a.state_dict())
    ours = LeanAdam(a.parameters(), lr=0.01, eps=1e-7)
    theirs = torch.optim.Adam(b.parameters(), lr=0.01, eps=1e-7, fused=True)
    gen = torch.Generator().manual_seed(0)
    for step in range(30):
        lr = 0.01 / (1.0 + 0.1 * step)  # a changing learning rate, as GUIDE's decay
        ours.param_groups[0]["lr"] = lr
        theirs.param_groups[0]["lr"] = lr
        x = torch.randn(32, 4, generator=gen)
        for net, opt in ((a, ours), (b, theirs)):
            opt.zero_grad()
            net(x).pow(2).mean().backward()
            opt.step()
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert not torch.equal(a.layers[0].weight, QNetwork(4, 3, hidden=(16, 8)).layers[0].weight)
    ours.zero_grad()
    assert all(p.grad is None for p in a.parameters())
    with pytest.raises(RuntimeError, match="no gradient; call backward"):
        ours.step()


@pytest.mark.parametrize(
    "kwargs, name",
    [(dict(lr=0.0), "lr"), (dict(lr=-1e-3), "lr"), (dict(lr=1e-3, eps=-1.0), "eps"),
     (dict(lr=1e-3, betas=(0.9, 1.0)), "betas")],
)  # fmt: skip
def test_lean_adam_bad_arguments_name_the_argument(kwargs, name):
    from tutorial_lib.dqn import LeanAdam

    with pytest.raises(ValueError, match=name):
        LeanAdam(QNetwork(4, 2).parameters(), **kwargs)
    with pytest.raises(ValueError, match="params"):
        LeanAdam([], lr=1e-3)


def test_act_follows_new_weight_tensors():
    import copy

    net = QNetwork(4, 2, hidden=(8,), activation="relu")
    obs = np.array([0.1, -0.2, 0.03, 0.4], dtype=np.float32)
    first = net.act(obs)
    out = net.layers[-2]  # the output Linear
    # a new tensor (not an in-place change): act must not keep the old views
    push = [-50.0, 50.0] if first == 0 else [50.0, -50.0]  # towards the other action
    out.bias = torch.nn.Parameter(torch.tensor(push))
    assert net.act(obs) == 1 - first
    net.double()  # every parameter becomes a new float64 tensor
    with torch.no_grad():
        expected = int(net(torch.from_numpy(obs).double()[None]).argmax())
    assert net.act(obs) == expected == 1 - first
    twin = copy.deepcopy(net)
    with torch.no_grad():
        twin.layers[-2].bias.copy_(-twin.layers[-2].bias)  # trains the copy only
    assert twin.act(obs) == first and net.act(obs) == 1 - first
