"""Committed curves reproduce to the bit: training on a CPU is deterministic in igx.

A run committed with its curves (`igx export curves`) is trained again here from scratch, alone,
over a prefix of its training, and every evaluation point of the prefix must equal the committed
one exactly (return mean and spread, episode length, success rate, episodes). The committed
runs trained in groups (of ten, and of four in the published Figure 2, docs/reproduction/minigrid/);
each seed trains alone here (a seed's results do not depend on its
group: docs/design.md "The group invariant: results do not depend on how a run is trained"). The
prefix is identical to the committed run by construction: the same resolved configuration,
frame budget included, stepped by the training loop's own evaluation schedule.

Bit-exactness holds on the CPU and torch build the curves were made with (their `.json` beside
them says which); elsewhere a failure names the first point that differs and both machines.
"""

from __future__ import annotations

import csv
import gzip
import json
import platform
from pathlib import Path

import pytest
import torch

import environments
from igx.agents.config import resolve
from igx.agents.group import update_group
from igx.agents.loop import evaluation_due
from igx.agents.trainer import Trainer

ROOT = Path(__file__).resolve().parent.parent.parent
# curves -> (the committed curves, what made them: a JSON naming cpu, torch and igx_commit)
SOURCES = {
    "ppo-late_explore-10-seeds": (ROOT / "tests/data/reproduction/ppo-late_explore-10-seeds.csv.gz",
                                  ROOT / "tests/data/reproduction/ppo-late_explore-10-seeds.json"),
    # the published Minigrid Figure 2 (docs/reproduction/minigrid/README.md)
    "figure2-minigrid": (ROOT / "docs/reproduction/minigrid/curves.csv.gz", ROOT / "docs/reproduction/minigrid/info.json"),
}
FIELDS = ("return_mean", "return_std", "episode_length_mean", "success_rate", "episodes")
PREFIX_FRAMES = 24576  # 12 updates of 2,048 frames: evaluations at 0, 8192, 16384, 24576


def committed(name: str) -> tuple[dict, dict[tuple[str, str, int], list[dict]]]:
    """The curves `name` by (algo, env, seed), and what made them."""
    curves, made = SOURCES[name]
    with gzip.open(curves, "rt", newline="") as table:
        rows = list(csv.DictReader(table))
    by_run: dict[tuple[str, str, int], list[dict]] = {}
    for row in rows:
        by_run.setdefault((row["algo"], row["env"], int(row["seed"])), []).append(row)
    return json.loads(made.read_text()), by_run


def evaluations_alone(algo: str, env: str, seed: int, up_to: int) -> list:
    """The seed's evaluations over its first `up_to` frames, as its worker takes them: frame 0
    before the first update, then after every update the schedule names."""
    config = resolve(algo, env, environments.get_env_info(env).family, {}).config
    trainer = Trainer({**config, "seed": seed}, seed)
    try:
        points = [trainer.evaluate()] if evaluation_due(0, 0, config) else []
        while trainer.frames < up_to:
            before = trainer.frames
            update_group([trainer])
            if evaluation_due(before, trainer.frames, config):
                points.append(trainer.evaluate())
        return points
    finally:
        trainer.close()


def differences(points: list, rows: list[dict]) -> list[str]:
    by_frames = {int(row["frames"]): row for row in rows}
    found = []
    for point in points:
        row = by_frames.get(point.frames)
        if row is None:
            found.append(f"frames {point.frames}: no committed point")
            continue
        for field in FIELDS:
            mine, theirs = getattr(point, field), type(getattr(point, field))(row[field])
            if mine != theirs:
                found.append(f"frames {point.frames} {field}: committed {theirs!r}, now {mine!r}")
    return found


# (curves, algo, env, seed): two seeds of a 10-seed group, and runs of the published Minigrid Figure 2
# (4-seed groups) from both of its halves (the grid was resumed at another commit, see its info.json):
# ELF (two streams, 4,096 frames an update), Teacher Distill then PPO (its phase switch depends on
# the whole budget, which the prefix keeps), ADVISOR, Teacher Distill, N-Distill+R, Expert Matching
# Reward+R, On-Policy Distill+R and PPO, on six of the eight maps
CASES = [
    ("ppo-late_explore-10-seeds", "ppo", "late_explore", 0),
    ("ppo-late_explore-10-seeds", "ppo", "late_explore", 7),
    ("figure2-minigrid", "elf", "single_branch", 1),
    ("figure2-minigrid", "teacher_distill_ppo", "single_branch", 2),
    ("figure2-minigrid", "advisor", "single_branch", 3),
    ("figure2-minigrid", "teacher_distill", "backtrack_1", 0),
    ("figure2-minigrid", "expert_matching_r", "early_explore_1", 2),
    ("figure2-minigrid", "elf", "late_explore", 1),
    ("figure2-minigrid", "n_distill_r", "early_explore_3", 3),
    ("figure2-minigrid", "on_policy_distill_r", "open", 0),
    ("figure2-minigrid", "ppo", "open", 2),
]


@pytest.mark.slow
@pytest.mark.parametrize("name, algo, env, seed", CASES)
def test_a_committed_run_reproduces_its_curve_to_the_bit(name, algo, env, seed):
    made, runs = committed(name)
    rows = runs[(algo, env, seed)]
    assert len(rows) == 129  # the paper's schedule over 2^20 frames: the committed run is whole
    points = evaluations_alone(algo, env, seed, PREFIX_FRAMES)
    assert [p.frames for p in points] == [0, 8192, 16384, 24576]
    # a control: the points tell seeds apart (a curve of zeros would match any seed's)
    other = next(key for key in sorted(runs) if key[:2] == (algo, env) and key[2] != seed)
    assert differences(points, runs[other])
    found = differences(points, rows)
    here = f"{platform.processor() or platform.machine()}, torch {torch.__version__}"
    assert not found, (f"{algo} on {env}, seed {seed}, differs from its committed curve (made on {made['cpu']}, "
                       f"torch {made['torch']}, igx {made['igx_commit']}; here {here}): " + "; ".join(found))


def test_the_comparison_names_the_point_and_field_that_differ():
    """The check cannot pass by comparing nothing: a changed value and a missing point are named."""
    from igx.agents.evaluate import EvalResult

    row = {"frames": "8192", "return_mean": "0.5", "return_std": "0.25", "episode_length_mean": "12.0",
           "success_rate": "0.5", "episodes": "512"}
    same = EvalResult(frames=8192, return_mean=0.5, return_std=0.25, episode_length_mean=12.0, success_rate=0.5,
                      episodes=512)
    assert differences([same], [row]) == []
    moved = EvalResult(frames=8192, return_mean=0.5000000001, return_std=0.25, episode_length_mean=12.0,
                       success_rate=0.5, episodes=512)
    assert differences([moved], [row]) == ["frames 8192 return_mean: committed 0.5, now 0.5000000001"]
    elsewhere = EvalResult(frames=16384, return_mean=0.5, return_std=0.25, episode_length_mean=12.0,
                           success_rate=0.5, episodes=512)
    assert differences([elsewhere], [row]) == ["frames 16384: no committed point"]
