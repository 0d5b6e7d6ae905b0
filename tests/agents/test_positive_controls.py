"""Positive controls: every algorithm of the Figure-2 table learns where the paper or the theory
says it does, under the Section 4 protocol (`section4_runs`: seeds 0, 1, 2 trained together,
each seed's final return the mean of its last 10% of evaluation points).

A "falls short" claim passes for an algorithm that learns nothing; these are claims such an
algorithm fails, and the last tests check that it does: the verdicts reject what lr = 0 records,
on every environment a control uses.

* Example I (the expert's path is the agent's optimal path, so imitation alone gets there):
  ADVISOR, On-Policy Distill+R and N-Distill+R reach V*_L - 0.05, as Teacher Distill and
  On-Policy Distill do (Section 4, S1: tests/agents/test_section4_claims.py).
* Example II (a blind first step; only the reward says where to go back): PPO reaches, and Teacher
  Distill then PPO reaches where Teacher Distill alone falls short (S2): its PPO phase learns.
  ELF reaches on Examples III and IV (S3, S4: tests/agents/test_section4_claims.py).
* Single Branch (Minigrid, the paper's counterpart of Example I): PPO "is often successful here,
  but often takes longer to reach the goal than methods that use the expert"; Expert Matching+R
  "learns a state-action loop for which the agent agrees with most of the expert's actions" and
  cycles in it, gaining matching reward, instead of finishing.

Measured frame budgets (3 seeds, this protocol, on a 2-core machine shared with other work):
PPO's seeds first succeed at 65k, 80k and 196k frames and the last solves the map from 376k on,
so it trains 2^19 frames (7 minutes). Expert Matching+R's seed 1 enters the loop at about 155k
frames and cycles in it to the end of 2^18 (53 updates); seed 0 loops in one goal colour only and
seed 2 solves the map, and at 2^19 the seeds wander in and out of loops, so it trains 2^18 (3
minutes). Teacher Distill then PPO is controlled on Example II, not on Single Branch: there its
distilled policy (0.926 = V*_L on every seed at the switch, 2^17 frames) is lost on every seed
within 16k frames of PPO (0.037, 0.003 and 0.926 at the first evaluation after the switch, 0.000
on all three at the second), and only PPO's own relearning brings two seeds back (0.89 and 0.86
at 2^17 frames).
"""

import pytest

import environments
from igx.agents import spec
from igx.agents.evaluate import EvalResult
from section4_runs import (FRAMES, REACHING_CLAIMS, SEED_SLACK, SEEDS, Runs, SeedRun, assert_falls_short,
                           assert_reaches, assert_solves, threshold, train, untrained)

slow = pytest.mark.slow

EXAMPLE_1 = ("advisor", "on_policy_distill_r", "n_distill_r")
EXAMPLE_2 = ("ppo", "teacher_distill_ppo")
SINGLE_BRANCH = ("ppo", "expert_matching_r")
SINGLE_BRANCH_PPO_FRAMES = 2**19
SOLVED = 0.9  # every seed's success rate: heading for one door blindly succeeds half the time
LOOP_FRAMES = 2**18
LOOP_UPDATES = 8  # consecutive updates (16,384 frames): a state of the policy, not one odd rollout
AT_THE_STEP_LIMIT = 0.95  # of max_steps, the training episodes' mean length in the loop
NO_ENV_REWARD = 0.05  # the training episodes' mean environment return in the loop


def test_every_algorithm_of_figure_2_has_a_positive_control():
    controlled = {algo for _, _, algo in REACHING_CLAIMS} | set(EXAMPLE_1) | set(EXAMPLE_2) | set(SINGLE_BRANCH)
    assert controlled == set(spec.figure2_ids())


@slow
@pytest.mark.parametrize("algo", EXAMPLE_1)
def test_reaches_the_agent_optimal_value_on_example_1(algo):
    assert_reaches(train(algo, "example_1"))


# Teacher Distill then PPO is the default suite's one training (about 45 s): its two phases cover
# imitation from the expert's own actions, PPO, and the switch between them with a fresh optimiser.
@pytest.mark.parametrize("algo", [pytest.param("ppo", marks=slow), "teacher_distill_ppo"])
def test_learns_from_the_reward_on_example_2(algo):
    assert_reaches(train(algo, "example_2"))


@slow
def test_ppo_solves_single_branch():
    assert_solves(train("ppo", "single_branch", SINGLE_BRANCH_PPO_FRAMES), SOLVED)


def loop_spans(runs: Runs) -> dict[int, int]:
    """Per seed, the most consecutive updates in a reward loop: training episodes that run to the
    step limit, earn no environment reward, and still collect positive shaped reward per step
    (train/reward_mean includes the +/- matching reward: positive means the agent takes the
    expert's action on most steps)."""
    limit = AT_THE_STEP_LIMIT * environments.get_env_info(runs.env).max_steps

    def looping(update: dict) -> bool:
        return (update.get("train/episode_length_mean", 0.0) >= limit
                and update.get("train/return_mean", 1.0) < NO_ENV_REWARD and update["train/reward_mean"] > 0.0)

    spans = {}
    for run in runs.seeds:
        longest = current = 0
        for update in run.updates:
            current = current + 1 if looping(update) else 0
            longest = max(longest, current)
        spans[run.seed] = longest
    return spans


def assert_reward_loop(runs: Runs) -> None:
    spans = loop_spans(runs)
    if max(spans.values()) < LOOP_UPDATES:
        lengths = [round(run.final_metric("train/episode_length_mean"), 1) for run in runs.seeds]
        rewards = [round(run.final_metric("train/reward_mean"), 3) for run in runs.seeds]
        raise AssertionError(f"{runs.describe()}: no seed loops for {LOOP_UPDATES} updates (longest per seed "
                             f"{spans}); final training episode lengths {lengths}, per-step shaped rewards {rewards}")


@slow
def test_expert_matching_r_learns_a_reward_loop_on_single_branch():
    assert_reward_loop(train("expert_matching_r", "single_branch", LOOP_FRAMES))


# -- the verdicts reject an algorithm that learns nothing ---------------------------------------
# `untrained` scores what lr = 0 would (see its docstring) in the time of a few evaluations.
NON_LEARNERS = [("advisor", "example_1"), ("teacher_distill_ppo", "example_2"), ("elf", "example_3"),
                ("elf", "example_4")]


@pytest.mark.parametrize("algo, env", NON_LEARNERS)
def test_a_non_learning_algorithm_does_not_reach(algo, env):
    runs = untrained(algo, env)
    with pytest.raises(AssertionError, match="below V"):
        assert_reaches(runs)
    assert (runs.finals < threshold(env) - SEED_SLACK).all(), runs.describe()  # every seed, not only the mean


def test_a_non_learning_algorithm_does_not_solve_single_branch():
    with pytest.raises(AssertionError, match="succeed in fewer"):
        assert_solves(untrained("ppo", "single_branch"), SOLVED)


def test_a_non_learning_algorithm_does_not_loop():
    # the loop's span of updates, each of 4 envs instead of 16 (rollouts as long, a quarter of the frames)
    runs = train("expert_matching_r", "single_branch", frames=LOOP_UPDATES * 512, learning=False, num_envs=4,
                 eval_every=LOOP_UPDATES * 512)
    assert len(runs.seeds[0].updates) == LOOP_UPDATES
    with pytest.raises(AssertionError, match="no seed loops"):
        assert_reward_loop(runs)


# -- the verdicts on made-up seeds ---------------------------------------------------------------
def synthetic(env: str, finals: list[float]) -> Runs:
    """Seeds whose final points all return `finals` (512 episodes each, sd 0.1)."""
    def point(value: float) -> EvalResult:
        return EvalResult(frames=FRAMES, return_mean=value, return_std=0.1, episode_length_mean=2.0,
                          success_rate=1.0, episodes=512)

    return Runs("synthetic", env, FRAMES, tuple(SeedRun(seed, (point(value),) * 2, ()) for seed, value in
                                                zip(SEEDS, finals)))


def test_reaching_needs_every_seed_near_the_line_not_only_the_mean():
    line = threshold("example_1")  # 0.93
    assert_reaches(synthetic("example_1", [0.98, 0.98, line - SEED_SLACK + 0.01]))
    with pytest.raises(AssertionError, match=r"seeds \[\(2, 0.87"):
        assert_reaches(synthetic("example_1", [0.98, 0.98, line - SEED_SLACK - 0.01]))  # mean 0.943


def test_falling_short_needs_the_interval_below_the_line_not_only_the_mean():
    assert_falls_short(synthetic("example_1", [0.86, 0.87, 0.88]))
    with pytest.raises(AssertionError, match="high bound is not below"):
        assert_falls_short(synthetic("example_1", [0.80, 0.90, 0.95]))  # mean 0.883, three seeds too spread
