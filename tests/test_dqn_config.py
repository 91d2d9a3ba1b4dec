"""Tests of tutorial_lib.dqn_config and dqn_presets: periods, epsilon schedules, the configs, the presets."""

import dataclasses
import importlib
import json

import pytest

from tutorial_lib.dqn import guide_epsilon, linear_epsilon
from tutorial_lib.dqn_config import (
    DEFAULT_RUN,
    DQNConfig,
    Episodes,
    GuideEpsilon,
    LinearEpsilon,
    RunConfig,
    Steps,
    config_differences,
    config_from_dict,
    config_to_dict,
)
from tutorial_lib.dqn_presets import (
    ACROBOT,
    GENERAL,
    GUIDE,
    GUIDE_RUN,
    MOUNTAINCAR,
    PRESETS,
    PROMPT,
    PROMPT_RUN,
    QUICK,
    SEARCHED,
    STABLE,
    TUNED,
    TUNED_RUN,
    preset_for,
    protocol_for,
)
from tutorial_lib.errors import ArgumentError

# --- periods -------------------------------------------------------------------


def test_steps_is_due_after_every_nth_environment_step():
    assert [s for s in range(1, 21) if Steps(4).due(s)] == [4, 8, 12, 16, 20]
    assert all(Steps(1).due(s) for s in range(1, 10))
    # the episode does not matter
    assert Steps(3).due(6, episode=0, episode_ended=False)
    assert not Steps(3).due(7, episode=5, episode_ended=True)


def test_episodes_is_due_at_the_end_of_every_nth_episode():
    ends = [(e, ended) for e in range(7) for ended in (False, True)]
    assert [e for e, ended in ends if Episodes(3).due(100, e, ended)] == [2, 5]
    assert [e for e, ended in ends if Episodes(1).due(100, e, ended)] == list(range(7))
    # the step does not matter: only the end of the episode
    assert Episodes(1).due(7, episode=0, episode_ended=True)
    assert not Episodes(1).due(8, episode=0, episode_ended=False)
    with pytest.raises(ArgumentError, match=r"Episodes\(n\).due needs the episode"):
        Episodes(2).due(10)


@pytest.mark.parametrize("period", [Steps, Episodes])
@pytest.mark.parametrize("n", [0, -4, 2.5, True, "4", None])
def test_a_period_is_a_positive_integer(period, n):
    with pytest.raises(ArgumentError, match=rf"{period.__name__}\(n\) must be an integer >= 1"):
        period(n)


def test_periods_are_frozen_values():
    assert Steps(4) == Steps(4) and Steps(4) != Episodes(4) and Steps(4) != Steps(5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        Steps(4).n = 5


# --- epsilon schedules ---------------------------------------------------------


def test_linear_epsilon_falls_per_environment_step_whatever_the_episode():
    schedule = LinearEpsilon(start=1.0, end=0.05, steps=1000)
    for step in (0, 1, 500, 999, 1000, 5000):
        for episode in (0, 3, 70):
            assert schedule(episode, step) == linear_epsilon(step, 1.0, 0.05, 1000)
    assert schedule(0, 0) == 1.0 and schedule(9, 500) == pytest.approx(0.525)
    assert schedule(0, 1000) == 0.05 and schedule(0, 10**6) == 0.05
    assert LinearEpsilon() == LinearEpsilon(1.0, 0.05, 10_000)


def test_guide_epsilon_falls_per_episode_whatever_the_step():
    schedule = GuideEpsilon(start=1.0, end=0.01, decay=0.995)
    for episode in (0, 1, 5, 8, 9, 50):
        for step in (0, 70, 5000):
            assert schedule(episode, step) == guide_epsilon(episode, 1.0, 0.01, 0.995)
    assert schedule(0, 0) == 1.0 and schedule(9, 0) == 0.01 and schedule(8, 0) > 0.01
    assert GuideEpsilon() == schedule
    assert GuideEpsilon(end=0.2)(40, 0) == 0.2  # the floor


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: LinearEpsilon(start=1.5), r"LinearEpsilon.start must be in \[0.0, 1.0\], got 1.5"),
        (lambda: LinearEpsilon(end=-0.1), r"LinearEpsilon.end must be in \[0.0, 1.0\], got -0.1"),
        (lambda: LinearEpsilon(0.5, 0.7), r"LinearEpsilon.end must be in \[0.0, 0.5\], got 0.7"),
        (lambda: LinearEpsilon(steps=0), r"LinearEpsilon.steps must be an integer >= 1, got 0"),
        (lambda: LinearEpsilon(steps=2.5), r"LinearEpsilon.steps must be an integer >= 1"),
        (lambda: GuideEpsilon(start=-1), r"GuideEpsilon.start must be in \[0.0, 1.0\], got -1"),
        (lambda: GuideEpsilon(end=2.0), r"GuideEpsilon.end must be in \[0.0, 1.0\], got 2.0"),
        (lambda: GuideEpsilon(decay=0.0), r"GuideEpsilon.decay must be in \(0.0, inf\], got 0.0"),
        (lambda: GuideEpsilon(decay=float("nan")), r"GuideEpsilon.decay must be in"),
        (lambda: GuideEpsilon(end="low"), r"GuideEpsilon.end must be a number, got 'low'"),
    ],
)
def test_bad_epsilon_schedules_name_the_field_and_its_range(make, message):
    with pytest.raises(ArgumentError, match=message):
        make()


# --- the configs ---------------------------------------------------------------


def test_presets_hold_the_guides_and_the_tuned_recipes():
    assert (GUIDE.hidden, GUIDE.activation, GUIDE.output_activation, GUIDE.loss) == (
        (24, 48),
        "tanh",
        None,
        "mse",
    )
    assert (GUIDE.lr, GUIDE.lr_decay, GUIDE.gamma, GUIDE.batch_size) == (0.01, 0.01, 1.0, 64)
    assert GUIDE.buffer_capacity == 100_000 and GUIDE.learning_starts == 1
    assert GUIDE.train_every == Episodes(1)
    assert GUIDE.target_update_every is None and not GUIDE.double_dqn
    assert GUIDE.n_step == 1 and GUIDE.max_grad_norm is None
    assert GUIDE.epsilon == GuideEpsilon(start=1.0, end=0.01, decay=0.995)
    assert GUIDE.truncation_is_terminal

    assert (GUIDE_RUN.env_id, GUIDE_RUN.max_episodes, GUIDE_RUN.max_steps) == (
        "CartPole-v0",
        2000,
        None,
    )
    assert (GUIDE_RUN.solved_by, GUIDE_RUN.solved_window) == ("train_mean", 100)
    assert GUIDE_RUN.solved_threshold is None and not GUIDE_RUN.stop_when_solved  # env's 195

    assert (TUNED.hidden, TUNED.activation, TUNED.loss, TUNED.lr) == (
        (128, 128),
        "relu",
        "huber",
        5e-3,
    )
    assert TUNED.output_activation is None and TUNED.lr_decay == 0.0 and TUNED.gamma == 0.99
    assert (TUNED.batch_size, TUNED.buffer_capacity, TUNED.learning_starts) == (64, 50_000, 500)
    # both periods in environment steps: a gradient step every 4, a target sync every 100
    assert (TUNED.train_every, TUNED.target_update_every) == (Steps(4), Steps(100))
    assert not TUNED.double_dqn and TUNED.n_step == 3 and TUNED.max_grad_norm == 10.0
    assert TUNED.epsilon == LinearEpsilon(start=1.0, end=0.02, steps=3000)
    assert not TUNED.truncation_is_terminal

    assert (TUNED_RUN.env_id, TUNED_RUN.max_episodes, TUNED_RUN.max_steps) == (
        "CartPole-v1",
        None,
        60_000,
    )
    assert (TUNED_RUN.solved_by, TUNED_RUN.eval_episodes) == ("greedy_eval", 100)
    assert TUNED_RUN.stop_when_solved and TUNED_RUN.solved_threshold is None  # env's 475
    assert TUNED_RUN.eval_trigger is None

    with pytest.raises(dataclasses.FrozenInstanceError):
        GUIDE.lr = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        TUNED_RUN.max_steps = 1


def test_a_run_solves_at_its_own_threshold_else_the_envs():
    import gymnasium as gym

    assert GUIDE_RUN.threshold(gym.spec("CartPole-v0")) == 195.0
    assert TUNED_RUN.threshold(gym.spec("CartPole-v1")) == 475.0
    assert TUNED_RUN.replace(solved_threshold=100).threshold(gym.spec("CartPole-v1")) == 100.0
    assert RunConfig(env_id=None).threshold(None) is None  # an env made by hand, no spec
    # MountainCar's -110 counts; an env without one is never solved unless the run says
    assert TUNED_RUN.threshold(gym.spec("MountainCar-v0")) == -110.0
    assert TUNED_RUN.threshold(gym.spec("Pendulum-v1")) is None
    assert TUNED_RUN.replace(solved_threshold=-200).threshold(gym.spec("Pendulum-v1")) == -200.0


def test_the_configs_are_small_and_split_algorithm_from_protocol():
    algo = {f.name for f in dataclasses.fields(DQNConfig)}
    protocol = {f.name for f in dataclasses.fields(RunConfig)}
    assert len(algo) <= 18 and len(protocol) <= 11
    assert not algo & protocol
    assert not algo & {"env_id", "adam_eps", "gradient_steps", "tau", "epsilon_start"}
    # a unit is part of its number's value, not a field of its own
    removed = {"train_unit", "epsilon_schedule", "epsilon_end", "epsilon_decay"}
    assert not algo & (removed | {"exploration_steps"})
    assert protocol == {
        "env_id", "max_episodes", "max_steps", "solved_threshold", "solved_by",
        "solved_window", "eval_episodes", "eval_trigger", "stop_when_solved", "greedy_every",
        "give_up_after",
    }  # fmt: skip


@pytest.mark.parametrize(
    "change, message",
    [
        ({"batch_size": 200, "buffer_capacity": 100}, r"batch_size must be <= buffer_capacity"),
        ({"learning_starts": 200, "buffer_capacity": 100}, r"learning_starts must be <= buffer"),
        ({"learning_starts": 0}, r"learning_starts must be an integer >= 1, got 0"),
        ({"gamma": 1.5}, r"gamma must be in \[0.0, 1.0\], got 1.5"),
        ({"gamma": -0.1}, r"gamma must be in \[0.0, 1.0\], got -0.1"),
        ({"lr": 0.0}, r"lr must be in \(0.0, inf\), got 0.0"),
        ({"lr_decay": -0.1}, r"lr_decay must be in \[0.0, inf\)"),
        ({"loss": "l1"}, r"loss must be one of \['mse', 'huber'\], got 'l1'"),
        ({"activation": "swish"}, r"activation must be one of"),
        ({"output_activation": "softmax"}, r"output_activation must be one of"),
        ({"hidden": (24, 0)}, r"hidden must be an integer >= 1, got 0"),
        ({"n_step": 0}, r"n_step must be an integer >= 1, got 0"),
        ({"endings_per_batch": -1}, r"endings_per_batch must be an integer >= 0, got -1"),
        ({"endings_per_batch": 64}, r"endings_per_batch must be <= batch_size - 1 \(63\), got 64"),
        ({"endings_per_batch": 1.5}, r"endings_per_batch must be an integer >= 0, got 1.5"),
        ({"max_grad_norm": 0.0}, r"max_grad_norm must be in \(0.0, inf\]"),
        ({"batch_size": 2.5}, r"batch_size must be an integer >= 1, got 2.5"),
        ({"train_every": 1.0}, r"train_every must be Steps or Episodes"),
        ({"train_every": "episode"}, r"train_every must be Steps or Episodes"),
        ({"target_update_every": Episodes(1)}, r"target_update_every must be Steps \("),
        ({"epsilon": "linear"}, r"epsilon must be LinearEpsilon or GuideEpsilon"),
        ({"epsilon": 0.1}, r"epsilon must be LinearEpsilon or GuideEpsilon.*got 0.1"),
    ],
)
def test_bad_dqn_config_values_name_the_field(change, message):
    with pytest.raises(ArgumentError, match=message):
        DQNConfig(**change)
    with pytest.raises(ArgumentError, match=message):  # replace checks again
        GUIDE.replace(**change)


@pytest.mark.parametrize("name", ["train_every", "target_update_every"])
@pytest.mark.parametrize("value", [4, 0, 100, True])
def test_a_bare_int_period_is_refused_with_the_steps_form(name, value):
    """A bare number has no unit: the message shows how to write one, Steps(n)."""
    with pytest.raises(ArgumentError, match=rf"{name} must be Steps.*Steps\(.*got {value!r}"):
        TUNED.replace(**{name: value})


def test_no_target_network_is_none():
    assert TUNED.replace(target_update_every=None).target_update_every is None
    assert GUIDE.replace(target_update_every=Steps(10)).target_update_every == Steps(10)


@pytest.mark.parametrize(
    "change, name",
    [
        ({"max_episodes": None, "max_steps": None}, "max_episodes"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_episodes": 0}, "max_episodes"),
        ({"max_episodes": True}, "max_episodes"),
        ({"solved_by": "luck"}, "solved_by"),
        ({"solved_window": 0}, "solved_window"),
        ({"eval_episodes": 0}, "eval_episodes"),
        ({"eval_trigger": float("nan")}, "eval_trigger"),
        ({"solved_threshold": float("nan")}, "solved_threshold"),
        ({"greedy_every": 0}, "greedy_every must be an integer >= 1, got 0"),
        ({"greedy_every": 2.5}, "greedy_every must be an integer >= 1, got 2.5"),
        ({"give_up_after": 0}, "give_up_after must be an integer >= 1, got 0"),
    ],
)
def test_bad_run_config_values_name_the_field(change, name):
    with pytest.raises(ArgumentError, match=name):
        RunConfig(**change)
    with pytest.raises(ArgumentError, match=name):
        TUNED_RUN.replace(**change)


def test_replace_with_a_field_of_the_other_config_says_where_it_belongs():
    with pytest.raises(ArgumentError, match=r"max_steps belongs to RunConfig"):
        TUNED.replace(max_steps=5)
    with pytest.raises(ArgumentError, match=r"DQNConfig has no field env_id.*RunConfig"):
        GUIDE.replace(env_id="CartPole-v1")
    with pytest.raises(
        ArgumentError, match=r"RunConfig has no field lr \(lr belongs to DQNConfig\)"
    ):
        TUNED_RUN.replace(lr=0.1)
    # a removed field: no such field anywhere, and the message lists the fields there are
    for removed in ("tau", "train_unit", "epsilon_end", "exploration_steps"):
        with pytest.raises(ArgumentError, match=f"DQNConfig has no field {removed}") as info:
            GUIDE.replace(**{removed: 1})
        assert "belongs" not in str(info.value) and "'epsilon'" in str(info.value)
    # a good change is checked and copied, the preset stays as it was
    changed = TUNED_RUN.replace(max_steps=100)
    assert changed.max_steps == 100 and TUNED_RUN.max_steps == 60_000
    assert changed.replace(max_steps=60_000) == TUNED_RUN


# --- plain dicts, for checkpoints ----------------------------------------------

_PRESETS = [
    ("tutorial_lib.dqn_presets", "GUIDE"),
    ("tutorial_lib.dqn_presets", "GUIDE_RUN"),
    ("tutorial_lib.dqn_presets", "TUNED"),
    ("tutorial_lib.dqn_presets", "TUNED_RUN"),
    ("tutorial_lib.dqn_presets", "GENERAL"),
    ("tutorial_lib.dqn_presets", "ACROBOT"),
    ("tutorial_lib.dqn_presets", "MOUNTAINCAR"),
    ("tutorial_lib.dqn_presets", "STABLE"),
    ("tutorial_lib.dqn_presets", "SEARCHED"),
    ("tutorial_lib.dqn_presets", "QUICK"),
    ("tutorial_lib.dqn_presets", "PROMPT"),
    ("tutorial_lib.dqn_presets", "PROMPT_RUN"),
    ("tutorial_lib.swing", "SWING"),
    ("tutorial_lib.swing", "SWING_RUN"),
    ("tutorial_lib.swing", "SWING_TUNED"),
]


@pytest.mark.parametrize("module, name", _PRESETS)
def test_config_dicts_round_trip_every_preset(module, name):
    """Each preset goes to a dict of plain values (JSON can hold it) and back, unchanged."""
    config = getattr(importlib.import_module(module), name)
    data = config_to_dict(config)
    assert json.loads(json.dumps(data)) == data
    assert config_from_dict(type(config), json.loads(json.dumps(data))) == config
    assert set(data) == {f.name for f in dataclasses.fields(config)}


def test_config_dicts_keep_each_unit():
    config = GUIDE.replace(
        hidden=(7,), train_every=Episodes(3), target_update_every=Steps(9), epsilon=LinearEpsilon()
    )
    data = config_to_dict(config)
    assert data["hidden"] == [7]
    assert data["train_every"] == {"kind": "Episodes", "n": 3}
    assert data["target_update_every"] == {"kind": "Steps", "n": 9}
    assert data["epsilon"] == {"kind": "LinearEpsilon", "start": 1.0, "end": 0.05, "steps": 10_000}
    back = config_from_dict(DQNConfig, data)
    assert back == config and back.hidden == (7,) and back.train_every == Episodes(3)
    # the dict is checked like any config: a bare int period is refused
    with pytest.raises(ArgumentError, match=r"train_every must be Steps or Episodes"):
        config_from_dict(DQNConfig, {**data, "train_every": 3})


def test_other_environments_get_tuned_exploring_for_longer():
    # GENERAL is TUNED with only the exploration changed: 10 000 steps down to 0.05
    assert GENERAL.replace(epsilon=TUNED.epsilon) == TUNED
    assert GENERAL.epsilon == LinearEpsilon(start=1.0, end=0.05, steps=10_000)
    # Acrobot's preset is GENERAL with more, smaller updates; LunarLander's GENERAL itself
    assert preset_for("Acrobot-v1") is PRESETS["Acrobot-v1"] is ACROBOT
    assert ACROBOT.replace(train_every=Steps(4), lr=5e-3, target_update_every=Steps(100)) == GENERAL
    assert preset_for("LunarLander-v3") is GENERAL
    assert preset_for("Taxi-v3") is GENERAL  # not measured: the general recipe
    assert set(PRESETS) == {"CartPole-v1", "Acrobot-v1", "MountainCar-v0", "LunarLander-v3"}
    with pytest.raises(ArgumentError, match="env_id must be a Gymnasium id"):
        preset_for(None)


def test_stable_is_tuned_with_endings_in_every_batch_and_smaller_updates():
    assert config_differences(TUNED, STABLE) == {
        "lr": (5e-3, 2e-3),
        "lr_decay": (0.0, 1 / 15_000),
        "buffer_capacity": (50_000, 200_000),
        "endings_per_batch": (0, 4),
        "train_every": (Steps(4), Steps(1)),
        "target_update_every": (Steps(100), Steps(125)),
        "epsilon": (TUNED.epsilon, LinearEpsilon(start=1.0, end=0.1, steps=3_000)),
    }
    # "half of it after 15 000 updates, a third after 30 000"
    assert STABLE.lr / (1 + STABLE.lr_decay * 15_000) == pytest.approx(STABLE.lr / 2)
    assert STABLE.lr / (1 + STABLE.lr_decay * 30_000) == pytest.approx(STABLE.lr / 3)
    # its update schedule is Acrobot's; no other preset draws endings
    assert {n: getattr(STABLE, n) for n in ("train_every", "target_update_every")} == {
        n: getattr(ACROBOT, n) for n in ("train_every", "target_update_every")
    }
    others = (GUIDE, TUNED, GENERAL, ACROBOT, MOUNTAINCAR)
    assert all(config.endings_per_batch == 0 for config in others)


def test_searched_is_the_second_searchs_point_around_stable():
    assert config_differences(STABLE, SEARCHED) == {
        "hidden": ((128, 128), (256, 256)),
        "lr": (2e-3, 0.007289510349408332),
        "lr_decay": (1 / 15_000, 1 / 45_000),
        "batch_size": (64, 128),
        "learning_starts": (500, 100),
        "target_update_every": (Steps(125), Steps(60)),
        "epsilon": (STABLE.epsilon, LinearEpsilon(start=1.0, end=0.05, steps=1_500)),
        "endings_per_batch": (4, 8),
    }
    # "halves only after 45 000 updates"
    assert SEARCHED.lr / (1 + SEARCHED.lr_decay * 45_000) == pytest.approx(SEARCHED.lr / 2)


def test_quick_is_the_fourth_searchs_point_around_stable():
    assert config_differences(STABLE, QUICK) == {
        "lr": (2e-3, 0.00966078472757288),
        "lr_decay": (1 / 15_000, 1 / 5_000),
        "endings_per_batch": (4, 8),
        "learning_starts": (500, 100),
        "train_every": (Steps(1), Steps(4)),
        "target_update_every": (Steps(125), Steps(99)),
        "epsilon": (STABLE.epsilon, LinearEpsilon(start=1.0, end=0.05, steps=3_000)),
    }
    # "a rate of about 1e-2 halved after 5 000 updates"
    assert QUICK.lr / (1 + QUICK.lr_decay * 5_000) == pytest.approx(QUICK.lr / 2)


def test_cartpoles_preset_is_prompt_the_fifth_searchs_point_around_stable():
    assert preset_for("CartPole-v1") is PRESETS["CartPole-v1"] is PROMPT
    assert config_differences(STABLE, PROMPT) == {
        "lr": (2e-3, 0.009782027118002225),
        "lr_decay": (1 / 15_000, 1 / 2_000),
        "endings_per_batch": (4, 8),
        "learning_starts": (500, 100),
        "train_every": (Steps(1), Steps(2)),
        "target_update_every": (Steps(125), Steps(68)),
        "epsilon": (STABLE.epsilon, LinearEpsilon(start=1.0, end=0.05, steps=3_500)),
    }
    # "halved after 2 000 updates"
    assert PROMPT.lr / (1 + PROMPT.lr_decay * 2_000) == pytest.approx(PROMPT.lr / 2)


def test_protocol_for_gives_each_recipe_the_protocol_it_is_measured_under():
    assert protocol_for(PROMPT) is PROMPT_RUN and protocol_for(GUIDE) is GUIDE_RUN
    assert protocol_for(STABLE) is protocol_for(ACROBOT) is protocol_for(QUICK) is TUNED_RUN
    # looked up by value: an equal config made anew is the same recipe
    changes = {name: new for name, (_, new) in config_differences(STABLE, PROMPT).items()}
    assert protocol_for(STABLE.replace(**changes)) is PROMPT_RUN
    with pytest.raises(ArgumentError, match="config must be a DQNConfig, got 'PROMPT'"):
        protocol_for("PROMPT")


def test_prompts_protocol_is_the_tuned_one_tried_from_a_return_of_100():
    # the same rule (475 over 100 fresh greedy episodes, stop there), tried earlier
    assert config_differences(TUNED_RUN, PROMPT_RUN) == {"eval_trigger": (None, 100)}


def test_mountaincars_preset_is_the_zoos_with_its_network_held_for_16_steps():
    assert preset_for("MountainCar-v0") is PRESETS["MountainCar-v0"] is MOUNTAINCAR
    # rl-baselines3-zoo's MountainCar settings, where DQNConfig can say them
    assert (MOUNTAINCAR.hidden, MOUNTAINCAR.lr, MOUNTAINCAR.gamma) == ((256, 256), 4e-3, 0.98)
    assert (MOUNTAINCAR.buffer_capacity, MOUNTAINCAR.learning_starts) == (10_000, 1000)
    assert MOUNTAINCAR.target_update_every == Steps(600) and MOUNTAINCAR.n_step == 1
    # the zoo's 8 gradient steps of 128 every 16 steps, as one step of 1 024 every 16
    assert MOUNTAINCAR.train_every == Steps(16) and MOUNTAINCAR.batch_size == 8 * 128
    assert MOUNTAINCAR.epsilon == LinearEpsilon(start=1.0, end=0.07, steps=6_000)
    # the rest is TUNED's: the Huber loss, clipped gradients, a ReLU network
    assert (MOUNTAINCAR.loss, MOUNTAINCAR.max_grad_norm) == (TUNED.loss, TUNED.max_grad_norm)


def test_config_differences_lists_the_fields_that_differ_in_field_order():
    assert config_differences(TUNED, GENERAL) == {"epsilon": (TUNED.epsilon, GENERAL.epsilon)}
    assert config_differences(TUNED, TUNED) == {}
    assert list(config_differences(GENERAL, ACROBOT)) == [
        "lr",
        "train_every",
        "target_update_every",
    ]
    assert config_differences(TUNED_RUN, DEFAULT_RUN)["max_steps"] == (60_000, 50_000)
