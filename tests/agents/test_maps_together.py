"""Runs of one algorithm on several Minigrid maps train in one stack (docs/decisions.md "Runs of
one algorithm on several maps train together"): the batch key, the lockstep, the joined env sets
and, the point of it all, each run's bits as if it trained alone."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from environments.minigrid.maps import MAPS
from igx.agents.config import batch_key, lockstep_key, resolve
from igx.agents.group import GroupEnvs, update_group
from igx.agents.loop import in_lockstep
from igx.agents.trainer import Trainer

from tests.agents.test_together import SMALL, assert_same_state, members_of


def config_of(algo: str, env: str, family: str = "minigrid", **extra) -> dict:
    return resolve(algo, env, family, {**SMALL, **extra}).config


def train(runs: list[tuple[dict, int]]) -> tuple[list[Trainer], list[list]]:
    """The runs (configuration, seed) as one group, updated until their budget; each run's
    evaluations after every eval_every frames."""
    trainers = [Trainer({**config, "seed": seed}, seed) for config, seed in runs]
    evaluations: list[list] = [[] for _ in runs]
    budget, every = runs[0][0]["frames"], runs[0][0]["eval_every"]
    while trainers[0].frames < budget:
        update_group(trainers)
        if trainers[0].frames % every == 0:
            for mine, trainer in zip(evaluations, trainers):
                mine.append(trainer.evaluate())
    return trainers, evaluations


def test_the_batch_key_joins_one_configuration_on_every_minigrid_map_only():
    keys = {env: batch_key({**config_of("ppo", env), "seed": 0}) for env in MAPS}
    assert len(set(keys.values())) == 1
    assert batch_key({**config_of("ppo", "open"), "seed": 3}) == keys["open"]  # the seed is not part of it
    assert batch_key(config_of("ppo", "open", lr=5e-4)) != keys["open"]
    assert batch_key(config_of("elf", "open")) != keys["open"]
    assert batch_key(config_of("ppo", "open", precision="bf16")) != keys["open"]
    # the graph examples' networks differ in shape (one input per node and knowledge), ViZDoom's
    # learn seed by seed, a stored configuration may name no environment: their groups train alone
    assert batch_key(config_of("ppo", "example_1", "graph")) is None
    assert batch_key(resolve("ppo", "monster_room_1", "vizdoom", {}).config) is None
    assert batch_key({"lr": 0.1}) is None and batch_key({"env": "no_such_map"}) is None


def test_every_minigrid_map_gives_the_learner_one_network_shape():
    """What lets the maps share a stack: the same observation and action spaces, so the same
    parameters by name and shape."""
    shapes = set()
    for env in MAPS:
        trainer = Trainer({**config_of("elf", env), "seed": 0}, 0)
        try:
            shapes.add(tuple((net, name, tuple(p.shape)) for net, module in sorted(trainer.networks.items())
                             for name, p in module.named_parameters()))
        finally:
            trainer.close()
    assert len(shapes) == 1


@pytest.mark.parametrize("algo", ["ppo", "elf", "n_distill_r"])
def test_a_run_trains_alike_alone_and_in_a_batch_with_other_maps_runs(algo):
    """Seeds of three maps interleaved in one batch: each run's parameters, Adam moments and
    evaluations end bit for bit as when it trains alone."""
    le, open_, branch = (config_of(algo, env) for env in ("late_explore", "open", "single_branch"))
    runs = [(le, 0), (open_, 3), (le, 1), (branch, 5), (open_, 4)]
    together, together_evaluations = train(runs)
    assert len(together_evaluations[0]) == 4
    for index in (0, 1, 3):
        alone, alone_evaluations = train([runs[index]])
        assert alone_evaluations[0] == together_evaluations[index]
        assert_same_state(alone[0], together[index])
    # a positive control: the same seed on another map trains otherwise
    other, _ = train([(open_, 0)])
    assert not torch.equal(first_weight(other[0]), first_weight(together[0]))


def first_weight(trainer: Trainer) -> torch.Tensor:
    return next(iter(trainer.networks.values())).policy_head[0].weight


def test_env_sets_of_several_maps_step_as_each_steps_alone():
    """GroupEnvs joins each map's sets into one and answers in the group's seed order."""
    from environments.minigrid.vector import MinigridVecEnv

    maps = ["open", "late_explore", "open", "single_branch", "late_explore"]
    grouped = [MinigridVecEnv(m, [10 * i + j for j in range(3)]) for i, m in enumerate(maps)]
    alone = [MinigridVecEnv(m, [10 * i + j for j in range(3)]) for i, m in enumerate(maps)]
    for sets in (grouped, alone):
        for env in sets:
            env.reset()
    envs = GroupEnvs(grouped)
    assert sorted(map(sorted, envs.parts)) == [[0, 2], [1, 4], [3]]
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = rng.integers(0, 7, size=(len(maps), 3))
        obs, reward, terminated, truncated, info = envs.step_stacked(actions)
        for s, env in enumerate(alone):
            own = env.step(actions[s])
            for key in own[0]:
                np.testing.assert_array_equal(obs[key][s], own[0][key])
            np.testing.assert_array_equal(reward[s], own[1])
            np.testing.assert_array_equal(terminated[s], own[2])
            np.testing.assert_array_equal(truncated[s], own[3])
            np.testing.assert_array_equal(info["success"][s], own[4]["success"])
            for key in own[4]["final_obs"]:
                np.testing.assert_array_equal(info["final_obs"][key][s], own[4]["final_obs"][key])
    envs.release()
    for mine, theirs in zip(grouped, alone):  # the state came back to each set
        np.testing.assert_array_equal(mine.pose, theirs.pose)


def test_runs_of_several_maps_update_together_only_at_one_point_of_one_configuration():
    le, open_ = config_of("ppo", "late_explore"), config_of("ppo", "open")
    members = members_of(le, [0, 1]) + members_of(open_, [2]) + members_of(config_of("ppo", "open", lr=5e-4), [3])
    assert sorted(sorted(m.trainer.seed for m in c) for c in in_lockstep(members)) == [[0, 1, 2], [3]]
    update_group([members[2].trainer])
    assert sorted(sorted(m.trainer.seed for m in c) for c in in_lockstep(members)) == [[0, 1], [2], [3]]
    graph = config_of("ppo", "example_1", "graph")  # no batch key: its group hash
    assert lockstep_key(graph) == resolve("ppo", "example_1", "graph", SMALL).group
