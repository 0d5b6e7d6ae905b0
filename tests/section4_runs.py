"""Training and verdicts for the Section 4 claims and the algorithms' positive controls.

The paper gives no protocol for its Section 4 examples; igx uses 3 seeds (0, 1, 2) x 2^17 frames,
evaluating every 8192 frames (16 points of 512 episodes). A seed's *final* return is the mean of
its last max(1, ceil(0.1 n)) points (igx.report.stats.final_window: 2 of 16), as `igx compare`
scores a run. The three seeds of one (algorithm, environment) train together
(`igx.agents.group.update_group`: each seed's results are those it would get alone, and it
is several times faster), once per test session: `train` is cached, so every assertion about one
(algorithm, environment) reads the same training.

The verdicts, against V*_L (the exact agent-optimal value of `environments`, never a tuned number):

* *reaches*: the mean final over seeds is >= V*_L - MARGIN, and every seed's final is >=
  V*_L - MARGIN - SEED_SLACK, so that neither a mean lifted by one lucky seed nor an algorithm that
  learns nothing passes (an untrained network scores about 0.5 on the graph examples, 0 on Minigrid).
* *falls short*: the HIGH bound of the 95% interval of the mean final (igx.report.intervals: a
  t-based interval over the seeds, its standard error floored by the evaluation episodes' own
  noise) is < V*_L - MARGIN: the shortfall is more than the three seeds' spread and the
  evaluation noise can explain.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np

import environments
from igx.agents.config import resolve
from igx.agents.evaluate import EvalResult
from igx.agents.group import update_group
from igx.agents.trainer import Trainer
from igx.report.intervals import MeanEstimate, mean_estimate
from igx.report.stats import final_window

FRAMES, EVAL_EVERY, SEEDS = 2**17, 8192, (0, 1, 2)
MARGIN = 0.05  # "reaches V*_L": within 0.05 of it (the Section 4 claims as igx states them)
# A seed's own allowance below the reaching line: a seed's final is the mean of 2 x 512 episodes
# (an episode's return lies in [-0.2, 1] on the graphs and [0, 1] on Minigrid, so the evaluation
# noise of a final is at most 0.6 / sqrt(1024) ~ 0.02) plus the seed's own training luck. 0.05
# more lets one seed lag by twice the margin, while every seed of a non-learning algorithm (0.4
# and more below V*_L; test_positive_controls.py::test_a_non_learning_algorithm_does_not_reach
# holds each one below this floor) misses it by several times that.
SEED_SLACK = 0.05
LEVEL = 0.95

# Section 4's claims (S1-S4 of docs/reference.md "The paper's claims"), as (section, environment,
# algorithm). Every
# "falls short" is paired with the algorithm that reaches on the same environment: the shortfall
# is the algorithm's only where the environment can be learned under the same protocol.
REACHING_CLAIMS = [
    ("S1", "example_1", "teacher_distill"),
    ("S1", "example_1", "on_policy_distill"),
    ("S2", "example_2", "on_policy_distill"),
    ("S3", "example_3", "elf"),
    ("S4", "example_4", "elf"),
]
SHORTFALL_CLAIMS = [  # (section, environment, algorithm that falls short, algorithm that reaches)
    ("S2", "example_2", "teacher_distill", "on_policy_distill"),
    ("S3", "example_3", "teacher_distill", "elf"),
    ("S3", "example_3", "on_policy_distill", "elf"),
    ("S4", "example_4", "advisor", "elf"),
]


@dataclass(frozen=True)
class SeedRun:
    """One seed's evaluation curve and every update's training metrics."""

    seed: int
    evaluations: tuple[EvalResult, ...]
    updates: tuple[dict[str, float], ...]

    def final_points(self) -> tuple[EvalResult, ...]:
        return self.evaluations[-final_window(len(self.evaluations)):]

    def final_updates(self) -> tuple[dict[str, float], ...]:
        """The updates of the last 10% of training, the final points' share of the curve."""
        return self.updates[-final_window(len(self.updates)):]

    @property
    def final(self) -> float:
        return float(np.mean([point.return_mean for point in self.final_points()]))

    @property
    def final_success(self) -> float:
        return float(np.mean([point.success_rate for point in self.final_points()]))

    @property
    def noise_var(self) -> float:
        """The sampling variance of `final` from the evaluation episodes alone."""
        points = self.final_points()
        return float(np.mean([p.return_std ** 2 / p.episodes for p in points])) / len(points)

    def final_metric(self, name: str) -> float:
        """The mean of a training metric over the final updates that report it (an episode metric
        is only there when an episode ended during the update's collection)."""
        values = [update[name] for update in self.final_updates() if name in update]
        return float(np.mean(values)) if values else float("nan")


@dataclass(frozen=True)
class Runs:
    """The seeds of one (algorithm, environment, configuration)."""

    algo: str
    env: str
    frames: int
    seeds: tuple[SeedRun, ...]

    @property
    def finals(self) -> np.ndarray:
        return np.array([run.final for run in self.seeds])

    @property
    def estimate(self) -> MeanEstimate:
        return mean_estimate(self.finals, noise_var=np.array([run.noise_var for run in self.seeds]))

    def describe(self) -> str:
        low, high = self.estimate.bounds(LEVEL)
        finals = ", ".join(f"{value:.3f}" for value in self.finals)
        success = ", ".join(f"{run.final_success:.3f}" for run in self.seeds)
        return (f"{self.algo} on {self.env} after {self.frames} frames: mean final return {self.finals.mean():.3f}, "
                f"{LEVEL:.0%} interval [{low:.3f}, {high:.3f}], seeds' finals [{finals}], success [{success}]")


def family_of(env: str) -> str:
    return environments.get_env_info(env).family


def threshold(env: str) -> float:
    """V*_L - MARGIN: the line a "reaches" claim clears and a "falls short" one stays below."""
    return environments.get_env_info(env).v_agent_optimal - MARGIN


def train(algo: str, env: str, frames: int = FRAMES, learning: bool = True, **overrides) -> Runs:
    """SEEDS of (algo, env) trained together for `frames`, evaluated every EVAL_EVERY frames (or
    the `eval_every` of `overrides`); one training per distinct call in a test session.
    `learning=False` trains with lr = 0 (below the range `igx run` accepts, so it is set after
    resolving): the algorithm that learns nothing."""
    return trained(algo, env, frames, learning, json.dumps(overrides, sort_keys=True))


@functools.cache
def trained(algo: str, env: str, frames: int, learning: bool, overrides: str) -> Runs:
    config = resolve(algo, env, family_of(env), {"frames": frames, "eval_every": EVAL_EVERY,
                                                 **json.loads(overrides)}).config
    if not learning:
        config["lr"] = 0.0
    trainers = [Trainer({**config, "seed": seed}, seed) for seed in SEEDS]
    evaluations: list[list[EvalResult]] = [[] for _ in SEEDS]
    updates: list[list[dict]] = [[] for _ in SEEDS]
    while trainers[0].frames < config["frames"]:
        for mine, metrics in zip(updates, update_group(trainers)):
            mine.append(metrics)
        if trainers[0].frames % int(config["eval_every"]) == 0:
            for mine, trainer in zip(evaluations, trainers):
                mine.append(trainer.evaluate())
    for trainer in trainers:
        trainer.close()
    return Runs(algo, env, int(config["frames"]), tuple(
        SeedRun(seed, tuple(e), tuple(u)) for seed, e, u in zip(SEEDS, evaluations, updates)))


def untrained(algo: str, env: str, frames: int = FRAMES) -> Runs:
    """What `train(algo, env, frames, learning=False)` scores, without its training: the initial
    networks evaluated for the final window's points (Adam with lr = 0 leaves every weight as it
    was, so lr = 0's final points evaluate these very networks, on other fresh episodes)."""
    config = resolve(algo, env, family_of(env), {"frames": frames, "eval_every": EVAL_EVERY}).config
    trainers = [Trainer({**config, "seed": seed}, seed) for seed in SEEDS]
    points = final_window(int(config["frames"]) // EVAL_EVERY)
    runs = Runs(algo, env, int(config["frames"]), tuple(
        SeedRun(seed, tuple(trainer.evaluate() for _ in range(points)), ()) for seed, trainer in zip(SEEDS, trainers)))
    for trainer in trainers:
        trainer.close()
    return runs


def assert_reaches(runs: Runs) -> None:
    line = threshold(runs.env)
    if runs.finals.mean() < line:
        raise AssertionError(f"{runs.describe()}: the mean is below V*_L - {MARGIN} = {line:.3f}")
    lagging = [(run.seed, round(run.final, 3)) for run in runs.seeds if run.final < line - SEED_SLACK]
    if lagging:
        raise AssertionError(f"{runs.describe()}: seeds {lagging} are below V*_L - {MARGIN} - {SEED_SLACK} = "
                             f"{line - SEED_SLACK:.3f}")


def assert_falls_short(runs: Runs) -> None:
    line = threshold(runs.env)
    _, high = runs.estimate.bounds(LEVEL)
    if not high < line:
        raise AssertionError(f"{runs.describe()}: the interval's high bound is not below V*_L - {MARGIN} = {line:.3f}")


def assert_solves(runs: Runs, rate: float) -> None:
    """Every seed's final success rate (the share of evaluation episodes that end at the goal) is
    at least `rate`."""
    failing = [(run.seed, round(run.final_success, 3)) for run in runs.seeds if run.final_success < rate]
    if failing:
        raise AssertionError(f"{runs.describe()}: seeds {failing} succeed in fewer than {rate:.0%} of the episodes")
