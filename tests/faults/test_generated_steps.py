"""Bad input, generated (default suite): hypothesis over what `step` is given (out-of-range actions,
wrong dtypes, wrong shapes, stepping after the end) on both paths of every family but ViZDoom ->
a ValueError naming what is valid, and the env exactly as it was; valid actions step."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import environments
from faults.harness import generated
from vec_steps import same

pytestmark = pytest.mark.faults

N = 3
FAMILIES = {"late_explore": ("igx/LateExplore-v0", 7), "example_1": ("igx/GraphExample1-v0", 3)}
DTYPES = [np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint64, np.float32, np.float64, np.bool_,
          np.complex64]


def arrays_of_every_dtype(shapes):
    """Arrays of each dtype in DTYPES. No subnormal floats: the test process flushes them to zero
    (tests/conftest.py, as the workers do), and hypothesis refuses to draw them then."""
    def of(dtype):
        elements = hnp.from_dtype(np.dtype(dtype), allow_subnormal=False) if np.dtype(dtype).kind in "fc" else None
        return hnp.arrays(dtype, shapes, elements=elements)

    return st.sampled_from(DTYPES).flatmap(of)


def valid_vector_actions(actions, num_actions: int) -> bool:
    try:
        array = np.asarray(actions)
    except ValueError:  # ragged
        return False
    return (array.dtype.kind in "iu" and array.shape == (N,)
            and bool(((array >= 0) & (array < num_actions)).all()))


vector_actions = st.one_of(
    arrays_of_every_dtype(hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=4)),
    hnp.arrays(np.int64, N, elements=st.integers(-3, 9)),
    st.lists(st.integers(-2, 8), max_size=4),
    st.none(), st.text(max_size=3), st.just([[0, 1], [2]]),
)


@pytest.mark.parametrize("env_id", FAMILIES)
@generated()
@given(actions=vector_actions)
def test_vector_step_refuses_bad_actions_and_changes_nothing(env_id, actions, fault_table):
    _, num_actions = FAMILIES[env_id]
    vec = environments.make_vec(env_id, list(range(N)))
    vec.reset()
    before = vec.state_dict()
    valid = valid_vector_actions(actions, num_actions)
    refused = refusal(lambda: vec.step(actions))
    expected = f"actions must be an integer array of shape ({N},) with values in 0..{num_actions - 1}"
    ok = refused is None if valid else (refused.startswith(expected) and same(vec.state_dict(), before))
    fault_table.record("generated vector-env actions", 1, int(ok), "invalid: ValueError, state unchanged")
    assert ok, (actions, refused)


def refusal(step) -> str | None:
    """The ValueError's message a step raised (None: it stepped)."""
    try:
        step()
    except ValueError as exc:
        return str(exc)
    return None


def gym_state(env) -> dict:
    """What a step could change, per family (the gymnasium envs have no state_dict)."""
    inner = env.unwrapped
    common = {"rng": inner.np_random.bit_generator.state}
    if hasattr(inner, "grid"):
        return {**common, "pos": tuple(inner.agent_pos), "dir": inner.agent_dir, "steps": inner.step_count,
                "grid": inner.grid.encode().copy(), "carrying": inner.carrying, "seen": inner.observed_color}
    return {**common, "node": inner._node, "knowledge": inner._knowledge, "x": inner._x, "steps": inner._step}


def valid_gym_action(action, num_actions: int) -> bool:
    if isinstance(action, (bool, np.bool_)):
        return False
    if isinstance(action, np.ndarray):
        return action.shape == () and action.dtype.kind in "iu" and 0 <= action.item() < num_actions
    return isinstance(action, (int, np.integer)) and 0 <= action < num_actions


gym_actions = st.one_of(
    st.integers(-5, 12), st.floats(allow_subnormal=False), st.booleans(), st.none(), st.text(max_size=3),
    st.integers(-2, 9).map(np.int64), arrays_of_every_dtype(hnp.array_shapes(min_dims=0, max_dims=1)),
)


@pytest.mark.parametrize("env_id", FAMILIES)
@generated()
@given(actions=st.lists(gym_actions, min_size=1, max_size=40))
def test_gym_step_refuses_bad_actions_and_steps_after_the_end(env_id, actions, fault_table):
    gym_id, num_actions = FAMILIES[env_id]
    env = gymnasium.make(gym_id).unwrapped  # no wrappers: the env itself must refuse
    env.reset(seed=0)
    over, problems = False, []
    for action in actions:
        before = gym_state(env)
        if not over and valid_gym_action(action, num_actions):
            _, _, terminated, truncated, _ = env.step(action)
            over = terminated or truncated
            continue
        expected = "the episode is over" if over else f"action must be an integer in 0..{num_actions - 1}"
        refused = refusal(lambda: env.step(action))
        if refused is None or not refused.startswith(expected) or not same(gym_state(env), before):
            problems.append((action, refused))
    env.reset(seed=1)
    env.step(0)  # a reset makes an ended env steppable again
    fault_table.record("generated gymnasium-env steps", 1, int(not problems),
                       "bad action or step after the end: ValueError, state unchanged")
    assert problems == []


@pytest.mark.parametrize("env_id", FAMILIES)
def test_gym_step_before_the_first_reset_is_refused(env_id):
    env = gymnasium.make(FAMILIES[env_id][0]).unwrapped
    with pytest.raises(ValueError, match=r"call reset\(\) before step\(\)"):
        env.step(0)
