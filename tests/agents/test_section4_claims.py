"""The paper's Section 4 results on the exact graph examples (decisions.md), 3 fixed seeds each.

"reaches" means the final return (mean of the last 10% of evaluation points, averaged over seeds)
is >= V*_L - 0.05 and "falls short" means below it, V*_L being the exact agent-optimal value the
environments package computes, not a number tuned to pass.
"""

import math

import numpy as np
import pytest

import environments
from igx.agents.config import resolve
from igx.agents.trainer import Trainer

FRAMES, EVAL_EVERY, SEEDS, MARGIN = 49152, 8192, (0, 1, 2), 0.05


def final_return(algo: str, env: str) -> float:
    finals = []
    for seed in SEEDS:
        config = resolve(algo, env, "graph", {"frames": FRAMES, "eval_every": EVAL_EVERY}).config
        trainer = Trainer({**config, "seed": seed}, seed)
        returns = []
        while trainer.frames < FRAMES:
            trainer.update()
            if trainer.frames % EVAL_EVERY == 0:
                returns.append(trainer.evaluate().return_mean)
        last = max(1, math.ceil(0.1 * len(returns)))
        finals.append(float(np.mean(returns[-last:])))
    return float(np.mean(finals))


def threshold(env: str) -> float:
    return environments.get_env_info(env).v_agent_optimal - MARGIN


CLAIMS = [
    ("example_1", "teacher_distill", "reaches"),
    ("example_1", "on_policy_distill", "reaches"),
    ("example_2", "teacher_distill", "falls short"),
    ("example_2", "on_policy_distill", "reaches"),
    ("example_3", "teacher_distill", "falls short"),
    ("example_3", "on_policy_distill", "falls short"),
    ("example_3", "elf", "reaches"),
    ("example_4", "advisor", "falls short"),
    ("example_4", "elf", "reaches"),
]


@pytest.mark.parametrize("env, algo, verdict", CLAIMS)
def test_section4_claim(env, algo, verdict):
    value = final_return(algo, env)
    if verdict == "reaches":
        assert value >= threshold(env), f"{algo} on {env}: {value:.3f} < V*_L - {MARGIN}"
    else:
        assert value < threshold(env), f"{algo} on {env}: {value:.3f} >= V*_L - {MARGIN}"
