"""The single environments GfsClik-v0 and GfsClikSchedule-v0: the checkers, seeding, bad
actions, reward = −J, rendering, pickling, AsyncVectorEnv and short SB3 PPO runs."""

from __future__ import annotations

import math
import os
import pickle
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import gymnasium
import numpy as np
import pytest

from gfsclik import ActionError, ConfigError, GfsClikEnv, GfsClikScheduleEnv, ResetNeeded

NEUTRAL = np.zeros(62, dtype=np.float32)  # the neutral genome: plain CLIK
PLAIN = np.array([1.0, 1.0], dtype=np.float32)  # unit multipliers: plain CLIK

#: The one warning both checkers give about the raw [0, gain_scale] multiplier space.
NORMALIZED_SPACE_ADVICE = r"symmetric and normalized"


def run_schedule_episode(env, action=PLAIN, seed=0):
    """Runs a whole episode with a constant action: (return, steps, last info)."""
    env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        _, r, terminated, truncated, info = env.step(action)
        ret += r
        steps += 1
        if terminated or truncated:
            return ret, steps, info


# --- the checkers ---------------------------------------------------------------------------


def _no_warnings(check, env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check(env)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize(
    "make",
    [
        lambda: GfsClikEnv(),
        lambda: GfsClikEnv(scenario="random", reward="neg_log_j"),
        lambda: gymnasium.make("GfsClik-v0").unwrapped,
        lambda: GfsClikScheduleEnv(normalize_actions=True),
        lambda: GfsClikScheduleEnv(decision_interval=50, scenario="random", normalize_actions=True),
        lambda: gymnasium.make("GfsClikSchedule-v0", normalize_actions=True).unwrapped,
    ],
)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(make):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    _no_warnings(check_env, make())
    _no_warnings(sb3_check_env, make())


def test_checkers_pass_through_gymnasium_make():
    # The wrapped env: gymnasium's checker only notes it is wrapped; SB3's has nothing to say.
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for env_id, kwargs in [("GfsClik-v0", {}), ("GfsClikSchedule-v0", {"normalize_actions": True})]:
        _no_warnings(sb3_check_env, gymnasium.make(env_id, **kwargs))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(gymnasium.make(env_id, **kwargs))
        assert all("different from the unwrapped version" in str(w.message) for w in caught)


#: An install without pygame (the package's own dependencies only): pygame is hidden before
#: gfsclik is imported, then both checkers run on ``gymnasium.make(...).unwrapped`` with the
#: render check, which makes the env in every mode it advertises.
_WITHOUT_PYGAME = """
import sys, warnings
sys.modules["pygame"] = None
import gymnasium, gfsclik
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
for env_id in ("GfsClik-v0", "GfsClikSchedule-v0"):
    env = gymnasium.make(env_id).unwrapped
    assert env.metadata["render_modes"] == ["rgb_array"], env.metadata
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
        sb3_check_env(gymnasium.make(env_id).unwrapped)
    assert [str(w.message) for w in caught] == [], [str(w.message) for w in caught]
    try:
        type(env)(render_mode="human")
    except gfsclik.ConfigError as e:
        assert "needs pygame" in str(e), e
    else:
        raise AssertionError("human mode without pygame was accepted")
print("ok")
"""


def test_checkers_pass_on_an_install_without_pygame():
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", _WITHOUT_PYGAME], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr


def test_raw_multiplier_space_only_draws_the_normalization_advice():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for check in (check_env, sb3_check_env):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check(GfsClikScheduleEnv(normalize_actions=False))
        messages = [str(w.message) for w in caught]
        assert len(messages) == 1 and NORMALIZED_SPACE_ADVICE in messages[0], messages


def test_spaces_match_the_documentation():
    env = GfsClikEnv()
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (62,), np.float32)
    assert env.observation_space.shape == (14,) and env.observation_space.dtype == np.float32
    s = GfsClikScheduleEnv(normalize_actions=False)
    assert s.action_space == gymnasium.spaces.Box(0.0, 2.0, (2,), np.float32)
    assert s.observation_space.shape == (13,)
    assert s.observation_space.low[4] == 0.0 and s.observation_space.high[12] == 1.0
    n = GfsClikScheduleEnv(normalize_actions=True)
    assert n.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    scaled = GfsClikScheduleEnv(config={"scheduler": {"gain_scale": 3.0}}, normalize_actions=False)
    assert scaled.action_space.high[0] == 3.0


#: Small conveyor sets (2 training, 2 held-out instances), so a conveyor env builds at once.
SMALL_CONVEYOR = {"tasks": {"conveyor": {"train_count": 2, "heldout_count": 2}}}

#: The names of the conveyor task's 4 belt entries, after the 13 every task has.
BELT_ENTRIES = ["belt_vx", "belt_vy", "t_handover_frac", "holds_object"]


@pytest.mark.parametrize(
    "make",
    [
        lambda: GfsClikScheduleEnv(task="conveyor", decision_interval=50, config=SMALL_CONVEYOR),
        lambda: gymnasium.make(
            "GfsClikSchedule-v0", task="conveyor", split="heldout", decision_interval=100,
            config=SMALL_CONVEYOR,
        ).unwrapped,
        lambda: GfsClikScheduleEnv(scenario="conveyor/heldout:1", decision_interval=100),
    ],
)
def test_conveyor_schedule_envs_pass_both_checkers_without_warnings(make):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make()
    assert env.observation_space.shape == (17,)
    _no_warnings(check_env, env)
    _no_warnings(sb3_check_env, make())


def test_the_conveyor_task_adds_the_belt_entries_and_the_others_keep_13():
    env = GfsClikScheduleEnv(task="conveyor", decision_interval=20, config=SMALL_CONVEYOR)
    static = GfsClikScheduleEnv(config=SMALL_CONVEYOR)
    space, base = env.observation_space, static.observation_space
    assert space.shape == (17,) and space.dtype == np.float32 and base.shape == (13,)
    for task in ("paths", "payload"):
        sizes = {"tasks": {task: {"train_count": 2, "heldout_count": 2}}}
        assert GfsClikScheduleEnv(task=task, config=sizes).observation_space == base
    # The first 13 entries are the static layout's; the belt's bounds are the documented ones.
    np.testing.assert_array_equal(space.low[:13], base.low)
    np.testing.assert_array_equal(space.high[:13], base.high)
    assert space.low[13:].tolist() == [-2.0, -2.0, -1.0, 0.0]
    assert space.high[13:].tolist() == [2.0, 2.0, 1.0, 1.0]
    assert env._core.obs_dim == 17 and static._core.obs_dim == 13
    assert env._core.observation_names[13:] == BELT_ENTRIES
    assert static._core.observation_names == env._core.observation_names[:13]
    # A whole episode: the belt velocity is constant, the time to the hand-over grows by
    # decision_interval·dt/T per step through 0, and the held flag flips once.
    obs, _ = env.reset(seed=0)
    rows = [obs]
    terminated = False
    while not terminated:
        obs, _, terminated, _, _ = env.step(np.zeros(2, np.float32))
        assert space.contains(obs)
        rows.append(obs)
    rows = np.array(rows)
    assert np.all(rows[:, 13:15] == rows[0, 13:15]) and 0 < np.hypot(*rows[0, 13:15]) <= 2
    assert np.all(np.diff(rows[:, 15]) > 0) and rows[0, 15] < 0 < rows[-1, 15]
    held = rows[:, 16]
    assert set(held.tolist()) == {0.0, 1.0} and np.count_nonzero(np.diff(held)) == 1
    # The layout is the env's: an override that would change its length is refused.
    with pytest.raises(ConfigError, match=r"`scenario` = \"train\" \(a 13-entry observation\)"):
        env.reset(options={"scenario": "train"})
    assert env.reset(options={"scenario": "conveyor/heldout:0"})[0].shape == (17,)
    with pytest.raises(ConfigError, match=r"17-entry observation.*13 entries"):
        static.reset(options={"scenario": "conveyor/heldout:0"})


def test_observations_describe_the_scenario():
    env = GfsClikEnv()
    obs, info = env.reset(seed=0)
    assert info == {"scenario": "train"}
    assert obs.dtype == np.float32 and obs.shape == (14,)
    np.testing.assert_allclose(obs[:3], [0.1311, -0.5174, 1.5273], rtol=1e-6)
    assert obs[13] == pytest.approx(6.0)
    obs2, _, terminated, truncated, info = env.step(NEUTRAL)
    np.testing.assert_array_equal(obs, obs2)
    assert obs2 is not obs
    assert terminated is True and truncated is False
    assert info["scenario"] == "train"
    for key in ("effort", "rmse", "max_position_error", "max_velocity_error", "fitness"):
        assert isinstance(info[key], float) and math.isfinite(info[key])
    assert info["position_violated"] is False and info["joint_limit_violated"] is False


def test_info_names_the_scenario_at_reset_and_on_every_step():
    # As python_bindings/README.md documents: `info["scenario"]` at reset and on every step of
    # the schedule env, also when each reset draws an instance of a task's set.
    env = GfsClikScheduleEnv(decision_interval=500, task="paths")
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        name = info["scenario"]
        assert name == env.scenario_name and name.startswith("paths/train:")
        while True:
            _, _, terminated, _, info = env.step(np.zeros(2, np.float32))
            assert info["scenario"] == name
            if terminated:
                break
        assert info["episode_result"]["scenario"] == name
    genome = GfsClikEnv(scenario="mc:3")
    assert genome.reset(seed=0)[1] == {"scenario": "mc:3"}
    assert genome.step(NEUTRAL)[4]["scenario"] == "mc:3"


# --- seeding and determinism ----------------------------------------------------------------


def _rollout(env, seed, actions):
    out = [env.reset(seed=seed)[0]]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term:
            out.append(env.reset()[0])
    return out


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert gymnasium.utils.env_checker.data_equivalence(x, y), (x, y)


def test_genome_env_is_deterministic_under_a_seed():
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-1, 1, 62).astype(np.float32) for _ in range(3)]
    for scenario in ("train", "mc:3", "random"):
        a = _rollout(GfsClikEnv(scenario=scenario), 7, actions)
        b = _rollout(GfsClikEnv(scenario=scenario), 7, actions)
        _assert_same(a, b)


def test_random_scenarios_follow_the_seed():
    env = GfsClikEnv(scenario="random")
    obs = {s: env.reset(seed=s)[0] for s in (0, 1, 2)}
    assert not np.array_equal(obs[0], obs[1]) and not np.array_equal(obs[1], obs[2])
    np.testing.assert_array_equal(env.reset(seed=1)[0], obs[1])
    assert env.scenario_name.startswith("mc-seed:")
    # Without a seed the stream continues: the next scenario is a new one.
    assert not np.array_equal(env.reset()[0], obs[1])
    # Fixed scenarios do not depend on the seed.
    fixed = GfsClikEnv(scenario="mc:5")
    np.testing.assert_array_equal(fixed.reset(seed=0)[0], fixed.reset(seed=99)[0])


def test_seed_rule_is_gfsclik_seeding():
    from gymnasium.utils import seeding

    from gfsclik._core import GenomeEnvCore
    from gfsclik._seeding import native_seed

    env = GfsClikEnv(scenario="random")
    obs, _ = env.reset(seed=42)
    core = GenomeEnvCore(None, "random")
    np.testing.assert_array_equal(obs, core.reset(native_seed(seeding.np_random(42)[0])))
    # An env that is never seeded starts from the core's own seed-0 stream.
    np.testing.assert_array_equal(GfsClikEnv(scenario="random").reset()[0], GenomeEnvCore(None, "random").reset(None))


def test_schedule_env_is_deterministic_under_a_seed():
    rng = np.random.default_rng(3)
    actions = [rng.uniform(-1, 1, 2).astype(np.float32) for _ in range(200)]
    for scenario in ("train", "random"):
        a = _rollout(GfsClikScheduleEnv(decision_interval=5, scenario=scenario), 11, actions)
        b = _rollout(GfsClikScheduleEnv(decision_interval=5, scenario=scenario), 11, actions)
        _assert_same(a, b)
    r0 = GfsClikScheduleEnv(scenario="random").reset(seed=0)[0]
    r1 = GfsClikScheduleEnv(scenario="random").reset(seed=1)[0]
    assert not np.array_equal(r0, r1)


def test_reset_options_override_the_scenario_for_one_episode():
    env = GfsClikEnv()
    env.reset(seed=0, options={"scenario": "test"})
    assert env.scenario_name == "test"
    env.reset()
    assert env.scenario_name == "train"
    s = GfsClikScheduleEnv()
    s.reset(options={"scenario": "mc:4"})
    assert s.scenario_name == "mc:4"
    with pytest.raises(ConfigError, match="'colour'"):
        env.reset(options={"colour": "red"})
    with pytest.raises(ConfigError, match="mc:999"):
        env.reset(options={"scenario": "mc:999"})


# --- reward = −J ----------------------------------------------------------------------------


def test_genome_env_reward_is_minus_j_and_the_log_transform_only_changes_the_reward():
    a, b = GfsClikEnv(), GfsClikEnv(reward="neg_log_j")
    a.reset(seed=0)
    b.reset(seed=0)
    _, ra, *_, ia = a.step(NEUTRAL)
    _, rb, *_, ib = b.step(NEUTRAL)
    assert ra == -ia["fitness"]
    assert rb == pytest.approx(-math.log(max(ia["fitness"], 1.0)), rel=1e-12)
    assert ia == ib


@pytest.mark.parametrize("interval", [1, 50])
def test_schedule_return_with_unit_multipliers_is_minus_j_of_plain_clik(interval):
    # Plain CLIK's J on the same scenario, from the genome env with the neutral genome (whose
    # gains are exactly the hand-tuned ones).
    clik = GfsClikEnv(scenario="test")
    clik.reset(seed=0)
    j = clik.step(NEUTRAL)[4]["fitness"]
    env = GfsClikScheduleEnv(decision_interval=interval, scenario="test", normalize_actions=False)
    ret, steps, info = run_schedule_episode(env)
    assert steps == math.ceil(6500 / interval)
    assert ret == pytest.approx(-j, rel=1e-9)
    assert info["fitness"] == pytest.approx(j, rel=1e-12)
    assert info["episode_result"]["fitness"] == info["fitness"]
    assert info["episode_result"]["scenario"] == "test"
    # The normalized space (the default): a = 0 is the unit multiplier.
    norm = GfsClikScheduleEnv(decision_interval=interval, scenario="test")
    ret_n, _, _ = run_schedule_episode(norm, np.zeros(2, np.float32))
    assert ret_n == ret


def test_schedule_info_is_small_per_step_and_complete_at_the_end():
    env = GfsClikScheduleEnv(decision_interval=1000, normalize_actions=False)
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(np.array([1.5, 0.5], np.float32))
    assert not term and trunc is False
    assert set(info) == {"effort", "penalty", "time_s", "kp", "kd", "scenario"}
    assert info["kp"] == 1.5 and info["kd"] == 0.5 and info["time_s"] == pytest.approx(1.0)
    assert r == -(info["effort"] + info["penalty"])


def test_a_violation_ends_the_schedule_episode_with_its_penalty():
    cfg = {"fitness": {"position_error_limit_m": 0.1}}  # the test start error is 0.188 m
    env = GfsClikScheduleEnv(scenario="test", config=cfg)
    env.reset(seed=0)
    _, r, term, _, info = env.step(PLAIN)
    assert term and info["penalty"] >= 1e15 and r <= -1e15
    assert info["episode_result"]["position_violated"] is True
    with pytest.raises(ResetNeeded):
        env.step(PLAIN)
    keep_going = GfsClikScheduleEnv(scenario="test", config=cfg, end_on_violation=False, decision_interval=500)
    ret, steps, info = run_schedule_episode(keep_going)
    assert steps == 13 and ret == pytest.approx(-info["fitness"], rel=1e-12)


# --- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(61, np.float32), r"shape \[61\]"),
        (np.zeros((2, 31), np.float32), r"shape \[2, 31\]"),
        (np.zeros(62, np.int64), "dtype int64"),
        (np.zeros(62, bool), "dtype bool"),
        (np.where(np.arange(62) == 4, np.nan, 0.0), r"action\[4\].*NaN"),
        (np.where(np.arange(62) == 7, 1.5, 0.0).astype(np.float32), r"action\[7\].*1\.5"),
        ([0.0] * 61, "61 values"),
        ("genome", "str"),
    ],
)
def test_genome_env_refuses_bad_actions(action, match):
    env = GfsClikEnv()
    env.reset(seed=0)
    with pytest.raises(ActionError, match=match):
        env.step(action)
    env.step(NEUTRAL)  # a refused action leaves the episode open


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize(
    "action, match",
    [
        (np.ones(3, np.float32), r"shape \[3\]"),
        (np.ones((1, 2), np.float32), r"shape \[1, 2\]"),
        (np.ones(2, np.int32), "dtype int32"),
        (np.ones(2, bool), "dtype bool"),
        (np.array([np.nan, 1.0]), "kp multiplier = NaN"),
        (np.array([1.0, 2.5], np.float32), "kd multiplier = 2.5"),
        (np.array([-0.5, 0.0], np.float32), "kp multiplier = -0.5"),
        ([1.0], "1 values"),
        ([1.0, 1.0, 1.0], "3 values"),
        (None, "NoneType"),
    ],
)
def test_schedule_env_refuses_bad_actions(action, match, normalize):
    env = GfsClikScheduleEnv(normalize_actions=normalize)
    env.reset(seed=0)
    if normalize and match.startswith("kd multiplier = 2.5"):
        match = "normalized kd multiplier = 2.5"
    if normalize and match.startswith("kp multiplier = -0.5"):
        action, match = np.array([-1.5, 0.0], np.float32), r"normalized kp multiplier = -1.5.*\[-1, 1\]"
    with pytest.raises(ActionError, match=match) as err:
        env.step(action)
    assert "expected" in str(err.value)
    env.step(np.zeros(2, np.float32) if normalize else PLAIN)


def test_lists_and_float64_arrays_are_accepted():
    env = GfsClikScheduleEnv()
    env.reset(seed=0)
    a = env.step([1.0, 1.0])
    env.reset(seed=0)
    b = env.step(np.array([1.0, 1.0]))
    assert gymnasium.utils.env_checker.data_equivalence(a, b)


def test_step_before_reset_and_after_the_end_raises_resetneeded():
    # (Through gymnasium.make, the OrderEnforcing wrapper refuses first, with its own error.)
    for env, action in [
        (GfsClikEnv(), NEUTRAL),
        (GfsClikScheduleEnv(), PLAIN),
        (gymnasium.make("GfsClik-v0").unwrapped, NEUTRAL),
        (gymnasium.make("GfsClikSchedule-v0").unwrapped, PLAIN),
    ]:
        with pytest.raises(ResetNeeded, match="reset"):
            env.step(action)
    env = GfsClikEnv()
    env.reset(seed=0)
    env.step(NEUTRAL)
    with pytest.raises(ResetNeeded, match="one step"):
        env.step(NEUTRAL)


def test_bad_constructor_arguments_are_config_errors():
    with pytest.raises(ConfigError, match="`nowhere`.*random"):
        GfsClikEnv(scenario="nowhere")
    with pytest.raises(ConfigError, match="neg_j"):
        GfsClikEnv(reward="j")
    with pytest.raises(ConfigError, match="render_mode"):
        GfsClikEnv(render_mode="ascii")
    with pytest.raises(ConfigError, match="decision_interval"):
        GfsClikScheduleEnv(decision_interval=0)
    with pytest.raises(ConfigError, match="decision_interval"):
        GfsClikScheduleEnv(decision_interval=2.5)
    with pytest.raises(ConfigError, match="controller.kp0"):
        GfsClikScheduleEnv(config={"controller": {"kp0": -1.0}})


# --- rendering ------------------------------------------------------------------------------


def test_rgb_array_frames_show_the_arm_and_change_as_it_moves():
    env = GfsClikScheduleEnv(decision_interval=100, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (500, 500, 3) and first.dtype == np.uint8
    for _ in range(10):
        env.step(PLAIN)
    later = env.render()
    assert later.shape == first.shape and not np.array_equal(first, later)
    g = GfsClikEnv(render_mode="rgb_array")
    g.reset(seed=0)
    before = g.render()
    g.step(NEUTRAL)
    after = g.render()  # with the whole end-effector path
    assert before.shape == (500, 500, 3) and not np.array_equal(before, after)


def test_frames_carry_the_time_and_the_gain_multipliers_as_text():
    from gfsclik.envs.rendering import TEXT, ArmRenderer, draw_text, text_width

    env = GfsClikScheduleEnv(decision_interval=100, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.unwrapped._core.gains is None
    env.step(np.array([0.5, -0.5], np.float32))  # multipliers (1.5, 0.5) at gain_scale 2
    assert env.unwrapped._core.gains == pytest.approx((1.5, 0.5))
    frame = env.render()
    # The text is the renderer's own: drawing the same strings on a blank frame of the same
    # data gives the same ink in the text rows.
    expected = np.zeros_like(frame)
    draw_text(expected, "t = 0.10 s / 6.00 s", 6, 6)
    draw_text(expected, "Kp x1.50  Kd x0.50", 6, 24)
    ink = np.all(expected == np.array(TEXT, np.uint8), axis=-1)
    assert ink.sum() > 200
    assert np.all(frame[ink] == np.array(TEXT, np.uint8))
    # The bar's label, and no gain text before a step or on the genome env.
    assert _has(frame[-30:, :40], TEXT)
    blank = ArmRenderer().frame(env.unwrapped._core.render_data())
    assert not _has(blank[20:40, 6 : 6 + text_width("Kp x1.50  Kd x0.50")], TEXT)


def _has(frame: np.ndarray, colour: "tuple[int, int, int]") -> bool:
    return bool(np.all(frame == np.array(colour, dtype=np.uint8), axis=-1).any())


def test_rgb_array_frames_of_a_conveyor_show_the_belt_and_the_object_while_it_rides():
    from gfsclik.envs.rendering import BELT, OBJECT

    # heldout:1 is a `pick` instance (the object arrives on the belt), heldout:0 a `place` one
    # (it leaves on the belt): the object is on the belt at t = 0 only for `pick`, at T only
    # for `place`.
    for sid, at_start, at_end in (("conveyor/heldout:1", True, False), ("conveyor/heldout:0", False, True)):
        g = GfsClikEnv(scenario=sid, render_mode="rgb_array")
        g.reset(seed=0)
        before = g.render()
        g.step(NEUTRAL)
        after = g.render()
        assert _has(before, BELT) and _has(after, BELT), sid
        assert _has(before, OBJECT) == at_start and _has(after, OBJECT) == at_end, sid
    static = GfsClikEnv(render_mode="rgb_array")
    static.reset(seed=0)
    static.step(NEUTRAL)
    frame = static.render()
    assert not _has(frame, BELT) and not _has(frame, OBJECT)


def test_render_without_a_mode_warns_and_returns_none():
    env = GfsClikEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert env.render() is None


def test_human_mode_opens_a_pygame_window(monkeypatch):
    pytest.importorskip("pygame")
    for env in (GfsClikEnv(render_mode="human"), GfsClikScheduleEnv(decision_interval=500, render_mode="human")):
        env.metadata = dict(env.metadata, render_fps=1000)
        env.reset(seed=0)
        env.step(env.action_space.sample() if isinstance(env, GfsClikEnv) else PLAIN)
        assert env._renderer is not None and env._renderer._window is not None
        env.close()
        assert env._renderer is None


def test_human_mode_without_pygame_is_a_clear_error(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pygame(name, *args, **kwargs):
        if name == "pygame":
            raise ImportError("No module named 'pygame'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pygame)
    env = GfsClikEnv(render_mode="human")
    with pytest.raises(ConfigError, match="pip install"):
        env.reset(seed=0)


# --- pickling and vector envs ---------------------------------------------------------------


def test_envs_pickle_as_their_constructor_arguments():
    for env in (
        GfsClikEnv(scenario="mc:2", reward="neg_log_j", config={"simulation": {"dt_s": 0.002}}),
        GfsClikScheduleEnv(decision_interval=25, end_on_violation=False, scenario="test", normalize_actions=True),
    ):
        env.reset(seed=3)
        clone = pickle.loads(pickle.dumps(env))
        assert clone._kwargs == env._kwargs
        assert clone.action_space == env.action_space
        assert clone.observation_space == env.observation_space
        a = env.action_space.sample()
        _assert_same(_rollout(env, 5, [a, a]), _rollout(clone, 5, [a, a]))


@pytest.mark.parametrize(
    "env_id, kwargs",
    [("GfsClik-v0", {"scenario": "random"}), ("GfsClikSchedule-v0", {"decision_interval": 100})],
)
def test_async_vector_env_runs_the_envs_in_subprocesses(env_id, kwargs):
    envs = gymnasium.vector.AsyncVectorEnv(
        [lambda: gymnasium.make(env_id, **kwargs) for _ in range(2)]
    )
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape[0] == 2 and obs.dtype == np.float32
        actions = envs.action_space.sample()
        if env_id == "GfsClikSchedule-v0":
            actions = np.ones((2, 2), np.float32)
        obs, rewards, terminated, truncated, info = envs.step(actions)
        assert np.all(np.isfinite(rewards)) and rewards.shape == (2,)
        # The same as two serial envs with the same seeds.
        for i in range(2):
            single = gymnasium.make(env_id, **kwargs)
            o, _ = single.reset(seed=i)
            o2, r, *_ = single.step(actions[i])
            np.testing.assert_array_equal(o2, obs[i])
            assert r == rewards[i]
    finally:
        envs.close()


# --- learning with stable-baselines3 ---------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda: gymnasium.make("GfsClik-v0", scenario="random"),
        lambda: gymnasium.make("GfsClikSchedule-v0", decision_interval=50, normalize_actions=True),
    ],
)
def test_sb3_ppo_learns_for_a_few_hundred_steps(make):
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = make()
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    model.learn(256)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    _, reward, *_ = env.step(action)
    assert math.isfinite(reward)
    assert model.num_timesteps >= 256


@pytest.mark.parametrize(
    "env_id,kwargs",
    [("GfsClik-v0", {}), ("GfsClikSchedule-v0", {"decision_interval": 500})],
)
def test_record_episode_statistics_wraps_both_envs(env_id, kwargs):
    # `episode` belongs to RecordEpisodeStatistics (and SB3's Monitor): the envs must not use it.
    env = gymnasium.wrappers.RecordEpisodeStatistics(gymnasium.make(env_id, **kwargs))
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if term or trunc:
            break
    assert info["episode"]["r"] == pytest.approx(-info["fitness"], rel=1e-9)


# --- the signed-log reward and the episode length -------------------------------------------


def _signed_log(r: float) -> float:
    """The formula the study runner used to apply in a Python wrapper."""
    return math.copysign(math.log1p(abs(r)), r)


def test_schedule_signed_log_reward_is_the_formula_of_the_raw_reward():
    kw = dict(decision_interval=500, scenario="test", normalize_actions=False)
    raw = gymnasium.make("GfsClikSchedule-v0", **kw)
    log = gymnasium.make("GfsClikSchedule-v0", reward="signed_log", **kw)
    assert raw.unwrapped.reward == "neg_j" and log.unwrapped.reward == "signed_log"
    a, _ = raw.reset(seed=4)
    b, _ = log.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    # Plain CLIK, then no gains at all: the arm loses the path (penalties of 1e15 and more).
    actions = [np.array([1.0, 1.0]), np.array([1.5, 0.5])] + [np.zeros(2)] * 20
    rewards = []
    for action in actions:
        a, r_raw, term_a, _, info_a = raw.step(action.astype(np.float32))
        b, r_log, term_b, _, info_b = log.step(action.astype(np.float32))
        assert r_log == _signed_log(r_raw)
        np.testing.assert_array_equal(a, b)
        assert term_a == term_b and info_a == info_b
        rewards.append(r_raw)
        if term_a:
            break
    assert term_a and min(rewards) < -1e15 and info_a["fitness"] > 1e15
    # The vector env applies the same transform.
    from gfsclik.vector import GfsClikScheduleVectorEnv

    vec_kw = dict(kw, scenario="train")
    venv = GfsClikScheduleVectorEnv(2, reward="signed_log", **vec_kw)
    vraw = GfsClikScheduleVectorEnv(2, **vec_kw)
    venv.reset(seed=1)
    vraw.reset(seed=1)
    for _ in range(3):
        _, rl, *_ = venv.step(np.ones((2, 2), np.float32))
        _, rr, *_ = vraw.step(np.ones((2, 2), np.float32))
        assert [float(x) for x in rl] == [_signed_log(float(x)) for x in rr]


def test_reward_transforms_of_both_envs():
    env = GfsClikEnv(reward="signed_log")
    env.reset(seed=0)
    _, r, _, _, info = env.step(NEUTRAL)
    assert r == -math.log1p(info["fitness"])
    with pytest.raises(ConfigError, match="`reward` = \"neg_log_j\""):
        GfsClikScheduleEnv(reward="neg_log_j")
    with pytest.raises(ConfigError, match="signed_log"):
        GfsClikScheduleEnv(reward="log")


def test_episode_decisions_is_the_length_of_a_complete_episode():
    env = GfsClikScheduleEnv(decision_interval=7, end_on_violation=False)
    assert env.episode_decisions is None
    env.reset(seed=0)
    assert env.episode_decisions == math.ceil(6000 / 7)
    _, steps, _ = run_schedule_episode(env)
    assert steps == env.episode_decisions
    test = GfsClikScheduleEnv(decision_interval=7, end_on_violation=False, scenario="test")
    _, steps, _ = run_schedule_episode(test)
    assert steps == test.episode_decisions
