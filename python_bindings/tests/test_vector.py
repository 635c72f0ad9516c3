"""The native vector envs (gfsclik.vector), their cores and the SB3 adapter (gfsclik.sb3).

The step-for-step tests compare the native vector env with gymnasium's SyncVectorEnv of single
envs. Two kinds of single env are used: `_LocalEnv`, a minimal gymnasium env over a one-sub-env
core that follows the single envs' documented conventions (seeding rule, info layout), so the
comparison is meaningful on its own; and the real `gymnasium.make(id)` envs.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from typing import Any, Dict, Optional

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv

import gfsclik
from gfsclik import ActionError, ConfigError, GfsClikError, ResetNeeded
from gfsclik._core import GenomeVectorCore, ScheduleVectorCore
from gfsclik._seeding import native_seed
from gfsclik.vector import GfsClikScheduleVectorEnv, GfsClikVectorEnv, _without_none

# Episodes of 12 decisions (6 s at 1 kHz, 500 control steps per action): several episodes,
# and therefore autoresets, in a few dozen steps.
SCHEDULE_KW: Dict[str, Any] = {"decision_interval": 500}


class _LocalEnv(gymnasium.Env):
    """A single env over a one-sub-env native core, with the single envs' conventions."""

    metadata = {"render_modes": []}

    def __init__(self, kind: str, **kwargs: Any) -> None:
        self.kind = kind
        vec = (GfsClikVectorEnv if kind == "genome" else GfsClikScheduleVectorEnv)(1, **kwargs)
        self._core = vec._core
        self.observation_space = vec.single_observation_space
        self.action_space = vec.single_action_space

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        native = None if seed is None else native_seed(self.np_random)
        obs = self._core.reset([native])
        return obs[0], {"scenario": self._core.scenarios()[0]}

    def step(self, action):
        obs, rew, term, trunc, info, finished = self._core.step(np.asarray(action)[None, :])
        single: Dict[str, Any] = {k: v[0].item() for k, v in info.items() if not k.startswith("_")}
        for _, episode, _ in finished:
            episode = _without_none(episode)
            if self.kind == "genome":
                single.update(episode)
            else:
                single["fitness"] = episode["fitness"]
                single["episode_result"] = episode
        single["scenario"] = self._core.scenarios()[0]  # as the single envs' info
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), single


def _assert_info_equal(a: Any, b: Any, path: str = "info") -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict), path
        assert sorted(a) == sorted(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            _assert_info_equal(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), path
        assert a.dtype == b.dtype and a.shape == b.shape, f"{path}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a, b)):
                _assert_info_equal(x, y, f"{path}[{i}]")
        else:
            np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert a == b or (a != a and b != b), f"{path}: {a!r} != {b!r}"


def _compare(native: VectorEnv, reference: VectorEnv, steps: int, seed: int) -> Dict[str, int]:
    """Runs both with the same seeded random actions; asserts equality at every step."""
    obs_a, info_a = native.reset(seed=seed)
    obs_b, info_b = reference.reset(seed=seed)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert obs_a.dtype == obs_b.dtype == np.float32
    _assert_info_equal(info_a, info_b)
    native.action_space.seed(seed)
    counts = {"terminated": 0, "autoresets": 0}
    ended = np.zeros(native.num_envs, dtype=bool)
    for t in range(steps):
        action = native.action_space.sample()
        a = native.step(action)
        b = reference.step(action)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), a[:4], b[:4]):
            assert x.dtype == y.dtype, f"step {t} {name}: {x.dtype} vs {y.dtype}"
            np.testing.assert_array_equal(x, y, err_msg=f"step {t} {name}")
        _assert_info_equal(a[4], b[4], f"step {t} info")
        counts["terminated"] += int(a[2].sum())
        counts["autoresets"] += int(ended.sum())
        # An autoreset step: reward 0, not terminated.
        assert (a[1][ended] == 0).all() and not a[2][ended].any()
        ended = a[2] | a[3]
    return counts


def _local_sync(kind: str, n: int, **kwargs: Any) -> SyncVectorEnv:
    return SyncVectorEnv([lambda: _LocalEnv(kind, **kwargs) for _ in range(n)])


# --- construction ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "env_id,cls", [("GfsClik-v0", GfsClikVectorEnv), ("GfsClikSchedule-v0", GfsClikScheduleVectorEnv)]
)
def test_make_vec_builds_the_native_env(env_id: str, cls: type) -> None:
    env = gymnasium.make_vec(env_id, num_envs=5, vectorization_mode="vector_entry_point")
    assert isinstance(env, cls) and isinstance(env, VectorEnv)
    assert env.num_envs == 5
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.observation_space.shape == (5, *env.single_observation_space.shape)
    assert env.action_space.shape == (5, *env.single_action_space.shape)
    assert env.single_action_space.dtype == np.float32
    assert env.spec is not None and env.spec.id == env_id
    obs, info = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    env.close()


def test_make_vec_passes_kwargs() -> None:
    env = gymnasium.make_vec(
        "GfsClikSchedule-v0",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        scenario="test",
        decision_interval=250,
        config={"scheduler": {"gain_scale": 3.0}},
        normalize_actions=False,
    )
    env.reset(seed=0)
    assert env.scenarios() == ["test"] * 3
    assert float(env.single_action_space.high[0]) == 3.0
    # 250 ms of simulated time per decision.
    steps = 0
    while True:
        steps += 1
        _, _, term, _, info = env.step(np.ones((3, 2), np.float32))
        np.testing.assert_allclose(info["time_s"], min(0.25 * steps, info["time_s"][0]))
        if term.all():
            break
    assert steps > 4 and info["time_s"][0] > 0.25 * (steps - 1)


def test_fresh_observation_arrays() -> None:
    env = GfsClikScheduleVectorEnv(2)
    a, _ = env.reset(seed=0)
    b, *_ = env.step(np.ones((2, 2), np.float32))
    c, *_ = env.step(np.ones((2, 2), np.float32))
    assert a is not b and b is not c and not np.shares_memory(b, c)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "scenario": "nope"}, "nope"),
        ({"num_envs": 2, "scenario": ["train"]}, "one name per sub-env"),
        ({"num_envs": 2, "decision_interval": 0}, "decision_interval"),
        ({"num_envs": 2, "render_mode": "human"}, "render_mode"),
        ({"num_envs": 2, "config": {"scheduler": {"gain_scale": -1}}}, "gain_scale"),
    ],
)
def test_bad_construction_raises_config_error(kwargs: Dict[str, Any], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        GfsClikScheduleVectorEnv(**kwargs)


@pytest.mark.parametrize(
    "num_envs,estimate",
    [
        (2**64, "about 4.98e15 GiB"),
        (2**31, "about 580000 GiB"),
        (10**6, "about 270.1 GiB"),
        (2**127 - 1, "about 4.60e34 GiB"),
    ],
)
@pytest.mark.parametrize("env_id", ["GfsClik-v0", "GfsClikSchedule-v0"])
def test_a_huge_num_envs_is_refused_with_its_memory_estimate_before_allocation(
    env_id: str, num_envs: int, estimate: str
) -> None:
    # The count, the memory it would take and the bound, raised before any sub-env is built
    # (a 2**64-sub-env allocation would never return; 10**6 would take the machine's memory).
    match = rf"`num_envs` = {num_envs} \({estimate} at ~290 KB per sub-env\): expected an integer in 1\.\.=4096"
    with pytest.raises(ConfigError, match=match):
        gymnasium.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    core = GenomeVectorCore if env_id == "GfsClik-v0" else ScheduleVectorCore
    with pytest.raises(ConfigError, match=match):
        core(num_envs)


def test_bad_genome_reward_raises_config_error() -> None:
    with pytest.raises(ConfigError, match="neg_log_j"):
        GfsClikVectorEnv(2, reward="-J")


# --- step for step against SyncVectorEnv ------------------------------------------------------


@pytest.mark.parametrize("scenario", ["train", "random"])
def test_schedule_equals_sync_of_local_envs(scenario: str) -> None:
    kw = dict(SCHEDULE_KW, scenario=scenario)
    native = GfsClikScheduleVectorEnv(4, **kw)
    counts = _compare(native, _local_sync("schedule", 4, **kw), steps=40, seed=11)
    # Several episodes per sub-env, so autoresets were compared too.
    assert counts["terminated"] >= 8 and counts["autoresets"] >= 8
    if scenario == "random":
        names = native.scenarios()
        assert len(set(names)) == 4 and all(n.startswith("mc-seed:") for n in names)


def test_schedule_per_sub_env_scenarios() -> None:
    names = ["train", "test", "mc:3", "random"]
    native = GfsClikScheduleVectorEnv(4, scenario=names, **SCHEDULE_KW)
    reference = SyncVectorEnv(
        [lambda s=s: _LocalEnv("schedule", scenario=s, **SCHEDULE_KW) for s in names]
    )
    _compare(native, reference, steps=30, seed=2)
    current = native.scenarios()
    assert current[:3] == ["train", "test", "mc:3"] and current[3].startswith("mc-seed:")


@pytest.mark.parametrize("scenario", ["train", "random"])
def test_genome_equals_sync_of_local_envs(scenario: str) -> None:
    native = GfsClikVectorEnv(3, scenario=scenario, reward="neg_log_j")
    counts = _compare(native, _local_sync("genome", 3, scenario=scenario, reward="neg_log_j"), 4, 5)
    assert counts["terminated"] == 6  # episodes on steps 0 and 2, resets on steps 1 and 3


def test_unseeded_reset_continues_the_streams() -> None:
    kw = dict(SCHEDULE_KW, scenario="random")
    native = GfsClikScheduleVectorEnv(3, **kw)
    reference = _local_sync("schedule", 3, **kw)
    native.reset(seed=7)
    reference.reset(seed=7)
    a, _ = native.reset()
    b, _ = reference.reset()
    np.testing.assert_array_equal(a, b)
    first = native.scenarios()
    native.reset()
    assert native.scenarios() != first


def test_list_of_seeds_and_reset_mask() -> None:
    kw = dict(SCHEDULE_KW, scenario="random")
    native = GfsClikScheduleVectorEnv(3, **kw)
    reference = _local_sync("schedule", 3, **kw)
    a, _ = native.reset(seed=[4, None, 9])
    b, _ = reference.reset(seed=[4, None, 9])
    np.testing.assert_array_equal(a, b)
    before = native.scenarios()
    mask = np.array([False, True, False])
    a, _ = native.reset(seed=1, options={"reset_mask": mask})
    b, _ = reference.reset(seed=1, options={"reset_mask": mask.copy()})
    np.testing.assert_array_equal(a, b)
    after = native.scenarios()
    assert after[0] == before[0] and after[2] == before[2] and after[1] != before[1]
    with pytest.raises(ConfigError, match="reset_mask"):
        native.reset(options={"reset_mask": [True, True, True]})
    with pytest.raises(ConfigError, match="options"):
        native.reset(options={"scenario": "test"})




@pytest.mark.parametrize(
    "env_id,kwargs,steps",
    [
        ("GfsClikSchedule-v0", dict(SCHEDULE_KW, scenario="train"), 40),
        ("GfsClikSchedule-v0", dict(SCHEDULE_KW, scenario="random"), 40),
        ("GfsClik-v0", {"scenario": "train"}, 4),
        ("GfsClik-v0", {"scenario": "random"}, 4),
    ],
)
def test_native_equals_sync_of_gymnasium_make(env_id: str, kwargs: Dict[str, Any], steps: int) -> None:
    importlib.import_module("gfsclik.envs.schedule_env")
    native = gymnasium.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    reference = gymnasium.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kwargs)
    assert native.single_observation_space == reference.single_observation_space
    assert native.single_action_space == reference.single_action_space
    counts = _compare(native, reference, steps=steps, seed=21)
    assert counts["terminated"] >= 6


# --- determinism across thread counts ---------------------------------------------------------

_DETERMINISM_SCRIPT = r"""
import hashlib, json, sys
import numpy as np
from gfsclik.vector import GfsClikScheduleVectorEnv, GfsClikVectorEnv
h = hashlib.sha256()
env = GfsClikScheduleVectorEnv(37, scenario="random", decision_interval=100)
obs, _ = env.reset(seed=123)
env.action_space.seed(1)
h.update(obs.tobytes())
for _ in range(150):
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    for x in (obs, rew, term, trunc):
        h.update(x.tobytes())
    h.update(json.dumps(sorted(info)).encode())
genome = GfsClikVectorEnv(6, scenario="random")
obs, _ = genome.reset(seed=5)
genome.action_space.seed(2)
for _ in range(2):
    obs, rew, term, trunc, info = genome.step(genome.action_space.sample())
    h.update(obs.tobytes()); h.update(rew.tobytes())
print(h.hexdigest())
"""


def test_results_do_not_depend_on_the_thread_count() -> None:
    digests = []
    for threads in ("1", "2", "3"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        out = subprocess.run(
            [sys.executable, "-c", _DETERMINISM_SCRIPT],
            env=env,
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0, out.stderr
        digests.append(out.stdout.strip())
    assert len(set(digests)) == 1, digests


# --- bad actions ------------------------------------------------------------------------------


def _fresh_schedule(n: int = 4) -> GfsClikScheduleVectorEnv:
    env = GfsClikScheduleVectorEnv(n)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize(
    "make_action,needle",
    [
        (lambda: np.ones((4, 3), np.float32), r"shape \[4, 3\]"),
        (lambda: np.ones((4,), np.float32), r"shape \[4\]"),
        (lambda: np.ones((4, 2), np.int64), "dtype int64"),
        (lambda: np.ones((4, 2), np.bool_), "dtype bool"),
        (lambda: "fast", "str"),
        (lambda: [[1.0, 1.0]] * 3, "3 rows"),
    ],
)
def test_bad_action_shape_or_dtype(make_action: Any, needle: str) -> None:
    env = _fresh_schedule()
    with pytest.raises(ActionError, match=needle) as e:
        env.step(make_action())
    assert "(4, 2)" in str(e.value)


@pytest.mark.parametrize("value,needle", [(np.nan, "NaN"), (np.inf, "inf"), (2.5, "2.5"), (-1.5, "-1.5")])
def test_bad_action_value_names_the_sub_env(value: float, needle: str) -> None:
    env = _fresh_schedule()
    action = np.ones((4, 2), np.float64)
    action[2, 1] = value
    with pytest.raises(ActionError, match=rf"sub-env 2: .*kd multiplier = {needle}"):
        env.step(action)


def test_rejected_actions_leave_every_sub_env_unchanged() -> None:
    env = _fresh_schedule()
    bad = np.ones((4, 2), np.float32)
    bad[3, 0] = np.nan
    with pytest.raises(ActionError):
        env.step(bad)
    obs, rew, *_ = env.step(np.ones((4, 2), np.float32))
    clean = _fresh_schedule()
    obs2, rew2, *_ = clean.step(np.ones((4, 2), np.float32))
    np.testing.assert_array_equal(obs, obs2)
    np.testing.assert_array_equal(rew, rew2)


def test_bad_genome_action_names_the_sub_env() -> None:
    env = GfsClikVectorEnv(3)
    env.reset(seed=0)
    action = np.zeros((3, 62), np.float32)
    action[1, 7] = 1.5
    with pytest.raises(ActionError, match=r"sub-env 1: .*1\.5"):
        env.step(action)


def test_ignored_actions_of_autoreset_sub_envs_are_not_checked() -> None:
    # SyncVectorEnv ignores the action of a sub-env being autoreset; so does the native env.
    env = GfsClikVectorEnv(2)
    env.reset(seed=0)
    env.step(np.zeros((2, 62), np.float32))
    obs, rew, term, _, _ = env.step(np.full((2, 62), np.nan, np.float32))
    assert not term.any() and (rew == 0).all()


def test_step_before_reset_raises_reset_needed() -> None:
    env = GfsClikScheduleVectorEnv(2)
    with pytest.raises(ResetNeeded, match="sub-env 0"):
        env.step(np.ones((2, 2), np.float32))
    assert issubclass(ResetNeeded, GfsClikError)


def test_bad_seeds_raise_config_error() -> None:
    core = ScheduleVectorCore(2)
    with pytest.raises(ConfigError, match="seeds"):
        core.reset([1])
    with pytest.raises(ConfigError, match=r"seeds\[1\]"):
        core.reset([1, -5])
    with pytest.raises(ConfigError, match="autoreset"):
        GenomeVectorCore(2, autoreset="never")


def test_same_step_core_returns_the_terminal_observation() -> None:
    core = ScheduleVectorCore(2, decision_interval=3000, autoreset="same_step")
    first = core.reset([0, 1])
    obs, rew, term, trunc, info, finished = core.step(np.ones((2, 2), np.float32))
    assert not term.any() and finished == []
    obs, rew, term, trunc, info, finished = core.step(np.ones((2, 2), np.float32))
    assert term.all() and [f[0] for f in finished] == [0, 1]
    np.testing.assert_array_equal(obs, first)  # reset to the fixed scenario's start
    assert all(f[2].dtype == np.float32 and f[2].shape == (13,) for f in finished)
    assert finished[0][1]["fitness"] == -rew[0] or finished[0][1]["fitness"] > 0


# --- stable-baselines3 ------------------------------------------------------------------------


def test_sb3_adapter_equals_dummy_vec_env() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from gfsclik.sb3 import make_sb3_vec_env

    kw = dict(SCHEDULE_KW, scenario="random")
    native = make_sb3_vec_env("GfsClikSchedule-v0", n_envs=3, seed=4, **kw)
    dummy = DummyVecEnv([lambda: _LocalEnv("schedule", **kw) for _ in range(3)])
    dummy.seed(4)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    dones_seen = 0
    for _ in range(40):
        action = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        native.step_async(action)
        dummy.step_async(action)
        a, b = native.step_wait(), dummy.step_wait()
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert a[1].dtype == b[1].dtype == np.float32
        np.testing.assert_array_equal(a[2], b[2])
        for ia, ib in zip(a[3], b[3]):
            assert ia["TimeLimit.truncated"] == ib["TimeLimit.truncated"]
            assert ("terminal_observation" in ia) == ("terminal_observation" in ib)
            if "terminal_observation" in ia:
                np.testing.assert_array_equal(ia["terminal_observation"], ib["terminal_observation"])
                assert ia["fitness"] == ib["fitness"]
                assert _without_none(ia["episode_result"]) == ib["episode_result"]
                dones_seen += 1
            for key in ("effort", "penalty", "time_s", "kp", "kd"):
                assert ia[key] == ib[key]
    assert dones_seen >= 6


def test_sb3_attributes_and_methods() -> None:
    pytest.importorskip("stable_baselines3")
    from gfsclik.sb3 import GfsClikSb3VecEnv

    venv = GfsClikSb3VecEnv("gfsclik:GfsClik-v0", n_envs=2)
    venv.reset()
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.get_attr("scenario_name", indices=[1]) == ["train"]
    venv.set_attr("tag", 3, indices=0)
    assert venv.get_attr("tag", indices=[0]) == [3]
    assert venv.env_method("get_wrapper_attr", "tag", indices=[0]) == [3]
    assert venv.env_is_wrapped(gymnasium.Wrapper) == [False, False]
    with pytest.raises(AttributeError, match="nope"):
        venv.get_attr("nope")
    with pytest.raises(ConfigError, match="env_id"):
        GfsClikSb3VecEnv("CartPole-v1")
    venv.step_async(np.zeros((2, 62), np.float32))
    obs, rew, dones, infos = venv.step_wait()
    assert dones.all() and all("terminal_observation" in i and "fitness" in i for i in infos)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("env_id", ["GfsClikSchedule-v0", "GfsClik-v0"])
def test_sb3_ppo_learns_with_vec_check_nan_and_vec_monitor(env_id: str) -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    from gfsclik.sb3 import make_sb3_vec_env

    kwargs = {"decision_interval": 250} if env_id == "GfsClikSchedule-v0" else {}
    venv = VecCheckNan(VecMonitor(make_sb3_vec_env(env_id, n_envs=4, seed=0, **kwargs)), raise_exception=True)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps >= 128
    assert len(model.ep_info_buffer) > 0


def test_conveyor_vector_envs_and_the_sb3_adapter_observe_17_entries() -> None:
    small = {"tasks": {"conveyor": {"train_count": 2, "heldout_count": 2}}}
    single = gfsclik.GfsClikScheduleEnv(task="conveyor", decision_interval=500, config=small)
    env = GfsClikScheduleVectorEnv(num_envs=3, task="conveyor", decision_interval=500,
                                   config=small)
    assert env.single_observation_space == single.observation_space
    assert env.single_observation_space.shape == (17,)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (3, 17) and obs.dtype == np.float32
    for _ in range(15):
        obs, *_ = env.step(np.zeros((3, 2), np.float32))
        assert obs.shape == (3, 17)
        assert all(env.single_observation_space.contains(o) for o in obs)
    static = GfsClikScheduleVectorEnv(num_envs=2, decision_interval=500)
    assert static.reset(seed=0)[0].shape == (2, 13)
    # Conveyor and static sub-envs together would observe different lengths.
    with pytest.raises(ConfigError, match=r"sub-env 1.*13-entry observation"):
        ScheduleVectorCore(2, ["conveyor/heldout:0", "train"])
    pytest.importorskip("stable_baselines3")
    from gfsclik.sb3 import make_sb3_vec_env

    sb3 = make_sb3_vec_env("GfsClikSchedule-v0", n_envs=2, seed=3, task="conveyor",
                           decision_interval=500, config=small)
    assert sb3.observation_space == single.observation_space
    first = sb3.reset()
    assert first.shape == (2, 17)
    ended = 0
    for _ in range(15):
        sb3.step_async(np.zeros((2, 2), np.float32))
        obs, _, dones, infos = sb3.step_wait()
        assert obs.shape == (2, 17)
        for done, info in zip(dones, infos):
            if done:
                ended += 1
                assert info["terminal_observation"].shape == (17,)
    assert ended >= 2
