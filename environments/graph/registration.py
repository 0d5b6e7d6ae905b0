"""Registers the graph examples' gymnasium ids (``igx/GraphExample1-v0`` ...); safe to call twice."""

import gymnasium

from environments.graph.examples import EXAMPLES


def register() -> None:
    for example in EXAMPLES.values():
        if example.gym_id in gymnasium.registry:
            continue
        # No max_episode_steps: the env truncates itself at MAX_STEPS, and a TimeLimit wrapper would
        # also flag an episode that enters a terminal on the last step as truncated.
        gymnasium.register(
            id=example.gym_id,
            entry_point="environments.graph.env:GraphExampleEnv",
            kwargs={"example_id": example.id},
        )
