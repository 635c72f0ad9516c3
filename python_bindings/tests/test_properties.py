"""Property-based tests (hypothesis) of the Python entry points (docs/LIMITS.md, "Property
tests"): random action sequences, shapes and dtypes through both gym envs and both native
vector envs, random config dicts, and the regressions of issue 12, each named after its class.

The test command runs the ``ci`` profile (25 examples per test); a long run:
``HYPOTHESIS_PROFILE=long .venv/bin/python -m pytest -q python_bindings/tests/test_properties.py``.
"""

from __future__ import annotations

import os
import threading
from typing import Any, Dict

import gymnasium
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import gfsclik  # noqa: F401  (registers the envs)
from gfsclik import ActionError, ConfigError, GfsClikError

settings.register_profile(
    "ci", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "long", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ENVS = {
    "GfsClik-v0": {},
    # Coarse decisions keep each step cheap.
    "GfsClikSchedule-v0": {"decision_interval": 500},
}

DTYPES = st.sampled_from(
    [np.float64, np.float32, np.float16, np.int64, np.int32, np.bool_, np.complex128, np.uint8]
)
ODD_VALUES = st.sampled_from([np.nan, np.inf, -np.inf, 5e-324, -0.0, 1.0 + 2**-52, -1.0 - 2**-52, 1e308])


def _check_action_outcome(env: Any, action: Any) -> None:
    """A step either succeeds with finite outputs or raises ActionError/ResetNeeded: never
    anything else, never NaN."""
    try:
        obs, reward, terminated, truncated, _ = env.step(action)
    except GfsClikError as e:
        assert str(e), "an error without a message"
        assert len(str(e)) < 2000, str(e)
        # A number in a message is printed short (no 320-digit subnormals).
        assert "0000000000000000000000000" not in str(e), str(e)
        return
    assert np.all(np.isfinite(np.asarray(obs))), obs
    assert np.all(np.isfinite(np.asarray(reward))), reward


@pytest.mark.parametrize("env_id", sorted(ENVS))
@given(
    data=st.data(),
    dtype=DTYPES,
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=70),
)
def test_prop_random_action_shapes_and_dtypes(env_id: str, data: Any, dtype: Any, shape: Any) -> None:
    env = gymnasium.make(env_id, **ENVS[env_id])
    env.reset(seed=0)
    action = data.draw(hnp.arrays(dtype, shape))
    _check_action_outcome(env, action)
    env.close()


@pytest.mark.parametrize("env_id", sorted(ENVS))
@given(data=st.data(), steps=st.integers(1, 4))
def test_prop_random_action_sequences(env_id: str, data: Any, steps: int) -> None:
    env = gymnasium.make(env_id, **ENVS[env_id])
    env.reset(seed=1)
    shape = env.action_space.shape
    for _ in range(steps):
        action = data.draw(
            hnp.arrays(np.float64, shape, elements=st.one_of(st.floats(-1.5, 1.5), ODD_VALUES))
        )
        _check_action_outcome(env, action)
        if data.draw(st.booleans()):
            env.reset()
    env.close()


@pytest.mark.parametrize("env_id", sorted(ENVS))
@given(data=st.data(), num_envs=st.integers(1, 3), dtype=DTYPES)
def test_prop_vector_env_actions(env_id: str, data: Any, num_envs: int, dtype: Any) -> None:
    env = gymnasium.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **ENVS[env_id]
    )
    env.reset(seed=2)
    single = env.single_action_space.shape
    shape = data.draw(st.sampled_from([(num_envs, *single), (num_envs + 1, *single), single, ()]))
    action = data.draw(hnp.arrays(dtype, shape, elements=st.one_of(st.just(0), st.just(1))))
    _check_action_outcome(env, action)
    env.close()


SECTIONS: Dict[str, Any] = {
    "arm": st.fixed_dictionaries(
        {},
        optional={
            "masses_kg": st.lists(st.floats(allow_nan=False), min_size=0, max_size=5),
            "link_lengths_m": st.lists(st.floats(0.01, 20.0), min_size=2, max_size=4),
            "gravity_mps2": st.floats(),
            "joint_limits_rad": st.lists(
                st.lists(st.floats(-7.0, 7.0), min_size=1, max_size=3), min_size=2, max_size=4
            ),
        },
    ),
    "plant": st.fixed_dictionaries(
        {}, optional={"mass_scale": st.lists(st.floats(0.5, 2.0), min_size=2, max_size=4)}
    ),
    "monte_carlo": st.fixed_dictionaries(
        {}, optional={"count": st.integers(-3, 2_000_000), "radius_m": st.lists(st.floats(0.0, 1.0), max_size=3)}
    ),
}


@given(config=st.fixed_dictionaries({}, optional=SECTIONS))
def test_prop_config_dicts_are_accepted_or_named(config: Dict[str, Any]) -> None:
    """A config dict builds an arm or raises ConfigError naming the key; a wrong array length
    says the expected and the given length."""
    try:
        gfsclik.Arm(config)
    except ConfigError as e:
        text = str(e)
        assert "`" in text, text
        assert "0000000000000000000000000" not in text, text
        for section in config.values():
            for key, value in section.items():
                if isinstance(value, list) and key in text and "invalid length" in text:
                    assert "expected an array of length" in text, text
        return


# ---------------------------------------------------------------------------------------------
# Regressions of issue 12, each named after its class.
# ---------------------------------------------------------------------------------------------


def test_strict_arrays_same_message_for_dicts() -> None:
    with pytest.raises(ConfigError, match=r"`arm.masses_kg`: invalid length 4, expected an array of length 3"):
        gfsclik.Arm({"arm": {"masses_kg": [1.0, 2.0, 3.0, 4.0]}})
    with pytest.raises(ConfigError, match=r"`plant.mass_scale`: invalid length 4"):
        gfsclik.Arm({"plant": {"mass_scale": [1.0, 1.0, 1.0, 1.0]}})


def test_unbounded_sizes_num_envs_refused_with_memory_estimate() -> None:
    with pytest.raises(ConfigError, match=r"num_envs.*100000.*GiB.*1\.\.=4096"):
        gymnasium.make_vec("GfsClik-v0", num_envs=100000, vectorization_mode="vector_entry_point")


def test_physical_parameters_have_finite_ranges() -> None:
    with pytest.raises(ConfigError, match=r"arm.masses_kg\[0\]` = 1e300"):
        gfsclik.Arm({"arm": {"masses_kg": [1e300, 1.0, 1.0]}})
    with pytest.raises(ConfigError, match=r"arm.link_lengths_m\[1\]` = 1e10"):
        gfsclik.Arm({"arm": {"link_lengths_m": [0.3, 1e10, 0.3]}})


@pytest.mark.parametrize("env_id", sorted(ENVS))
def test_messages_reset_options_not_a_dict(env_id: str) -> None:
    env = gymnasium.make(env_id, **ENVS[env_id])
    with pytest.raises(ConfigError, match=r"'notadict' \(a str\): expected None or a dict"):
        env.reset(options="notadict")
    vec = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **ENVS[env_id])
    with pytest.raises(ConfigError, match=r"'notadict' \(a str\): expected None or a dict"):
        vec.reset(options="notadict")


def test_messages_gene_named_once() -> None:
    env = gymnasium.make("GfsClik-v0")
    env.reset(seed=0)
    action = np.zeros(62)
    action[3] = 2.0
    with pytest.raises(ActionError) as info:
        env.step(action)
    text = str(info.value)
    assert "gene gene" not in text and "action[3]: gene σ4" in text, text


def test_messages_subnormal_printed_short() -> None:
    env = gymnasium.make("GfsClik-v0")
    env.reset(seed=0)
    action = np.zeros(62)
    action[0] = -1.0 - 2**-52
    with pytest.raises(ActionError) as info:
        env.step(action)
    assert len(str(info.value)) < 400, str(info.value)
    with pytest.raises(ConfigError) as cinfo:
        gfsclik.Arm({"arm": {"masses_kg": [5e-324, 1.0, 1.0]}})
    assert "5e-324" in str(cinfo.value), str(cinfo.value)


@pytest.mark.parametrize("env_id", sorted(ENVS))
def test_messages_env_used_from_several_threads(env_id: str) -> None:
    """Class "concurrent use": another thread stepping the same env gets a clear GfsClikError
    (not a bare `RuntimeError: Already borrowed`); the env stays usable."""
    env = gymnasium.make(env_id, **{**ENVS[env_id], **({"decision_interval": 6000} if env_id != "GfsClik-v0" else {})})
    env.reset(seed=0)
    core = env.unwrapped._core
    action = np.zeros(env.action_space.shape, dtype=np.float64)
    errors = []
    barrier = threading.Barrier(4)

    def worker() -> None:
        barrier.wait()
        for _ in range(3):
            try:
                core.reset(0, None)
                core.step(action)
            except GfsClikError as e:
                errors.append(e)
            except RuntimeError as e:  # pragma: no cover - the regression
                errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for e in errors:
        assert isinstance(e, GfsClikError), repr(e)
        assert "Already borrowed" not in str(e)
    env.reset(seed=0)
    env.step(action)


def test_single_writer_python_bench(tmp_path: Any) -> None:
    """Class "single writer": `python -m gfsclik.bench` (run_study) takes the output
    directory's lock; a second writer is refused, and the lock is released on return."""
    from gfsclik._core import StudyCore, StudyError
    from gfsclik.bench import run_study

    study = tmp_path / "s.toml"
    study.write_text(
        'name = "lock"\nout = "out"\nseeds = 1\nbudget = 4\nmonte_carlo = 1\n'
        '[[optimizers]]\nid = "random"\nconfig = { batch_size = 4 }\n'
    )
    holder = StudyCore(str(study))
    holder.acquire_lock()
    with pytest.raises(StudyError, match="another writer"):
        run_study(str(study), progress=False)
    with pytest.raises(StudyError, match="another writer"):
        StudyCore(str(study)).report()
    holder.release_lock()
    board = run_study(str(study), progress=False)
    assert board["rows"], board
    # Released on return: another writer may go on.
    StudyCore(str(study)).acquire_lock()
