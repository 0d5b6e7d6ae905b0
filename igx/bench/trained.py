"""Update speed over a run: a group's updates on rollouts of policies trained to several points.

A fresh network's rollouts repeat few observations (it wanders near the start), so measuring the
first updates of fresh networks would overstate what computing each distinct input once
(`igx.agents.distinct`, `igx.agents.acting`) buys over a whole run, whose later policies see more
of the map. Here a group of `seeds` seeds of `algo` trains from scratch to each point of
`frames_points`, as a worker trains it (the bench trains it itself, in the same invocation); at
each point a copy of the group (each seed's trained networks and Adam state, its own fresh
environments and generators) is timed, with both distinct-input levers (minibatches and the
collection's acting table), with the minibatches' only, and with neither: each lever's A/B on the
same policies, beside the distinct inputs a minibatch holds, the arithmetic of one update
(`igx.bench.arithmetic`: FLOPs a frame, against this core's product peak) and the cost of one
evaluation of a trained policy. The seeds are different runs, as in a grid: ten copies of one trained seed
measured 9-28% faster than ten seeds trained apart (their distinct counts fall into more
buckets). `run_average` turns the points into the frames/s a run sees on average (the
projection's).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

from igx.bench.arithmetic import count_update, gemm_peak_gflops
from igx.bench.timing import timed_calls, timed_windows
from igx.bench.training import build_trainers, lockstep_update

# mode -> (minibatches once per distinct input, the collection's acting table)
MODES = {"distinct_inputs": (True, True), "acting_every_row": (True, False), "every_row": (False, False)}


def adopt(trainer, trained) -> None:
    """`trainer` continues from `trained`'s networks, optimisers and frame count (its own
    environments and generators)."""
    for name, network in trainer.networks.items():
        network.load_state_dict(trained.networks[name].state_dict())
    for mine, theirs in zip(trainer.streams, trained.streams):
        mine.optimizer.load_state_dict(theirs.optimizer.state_dict())
    trainer.frames, trainer.updates = trained.frames, trained.updates


def distinct_per_minibatch(group: list, samples: int = 8) -> float:
    """Mean distinct inputs per seed in minibatches of the group's next rollouts (the count the
    distinct-input pass computes on), drawn as the learner draws them."""
    from igx.agents.distinct import DistinctInputs
    from igx.agents.group import active_streams, collect_group

    streams = active_streams(group)
    rollouts = collect_group(group, streams)
    first = [mine[0] for mine in rollouts]
    network = group[0].networks[streams[0][0].stream.network]
    obs = {k: torch.stack([r.obs[k].reshape(-1, *r.obs[k].shape[2:]) for r in first]) for k in first[0].obs}
    count, size = first[0].num_samples, group[0].settings.minibatch_size
    inputs = DistinctInputs(network, obs)
    generator = torch.Generator().manual_seed(0)
    totals = []
    for _ in range(samples):
        rows = torch.cat([torch.randperm(count, generator=generator)[:size] + s * count for s in range(len(group))])
        totals.append(inputs.of(rows).count / len(group))
    return sum(totals) / len(totals)


def measure_point(trained: list, algo: str, env_id: str, seconds: float, repeats: int, precision: str) -> dict:
    from igx.agents.group import GroupAnswer
    from igx.agents.optimise import StackedLearner

    # a budget far past the trained group's frames: a copy of a finished group still trains, however
    # many updates the windows take
    frames = trained[0].frames
    group = build_trainers(algo, len(trained), precision, env_id, frames=frames + 2**30)
    for trainer, own in zip(group, trained):
        adopt(trainer, own)
    point = {"frames": frames, "distinct_inputs_per_minibatch": distinct_per_minibatch(group),
             "minibatch_size": group[0].settings.minibatch_size}
    try:
        for mode, (minibatches, acting) in MODES.items():
            StackedLearner.by_distinct_input, GroupAnswer.by_distinct_input = minibatches, acting
            point[mode] = timed_windows(lambda: lockstep_update(group), seconds, repeats)
    finally:
        StackedLearner.by_distinct_input = GroupAnswer.by_distinct_input = True
    point["arithmetic"] = count_update(lambda: lockstep_update(group))  # both levers on, as a worker trains
    point["evaluation_s"] = timed_calls(trained[0].evaluate, 1)
    point["evaluation_episode_length"] = trained[0].evaluate().episode_length_mean
    point["checkpoint_s"] = checkpoint_seconds(trained[0])
    return point


def checkpoint_seconds(trainer, repeats: int = 3) -> list[float]:
    """What one checkpoint of a trained run costs its worker: its files written as a worker's
    checkpointer writes them (`igx.runs.checkpoints.write_checkpoint_files`; the registry record,
    one small write, is not timed)."""
    from igx.runs.checkpoints import write_checkpoint_files

    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "checkpoint.pt"
        return timed_calls(lambda: write_checkpoint_files(path, trainer.state_dict()), repeats)


def measure_trained_group(algo: str, env_id: str, seeds: int, frames_points: list[int], seconds: float,
                          repeats: int, precision: str = "fp32", budget: int | None = None,
                          states_dir: str | None = None) -> dict:
    """Frames/s of a `seeds`-seed group at frame 0 and at each of `frames_points` of its own
    training (in each of MODES), and the training it took to get there.
    `budget`: the trained group's frame budget (default the paper's; its last point is its end).
    `states_dir`: where each point's trained states are saved (`states_path`) for
    `measure_trained_batch`."""
    trained = build_trainers(algo, seeds, precision, env_id, frames=budget)
    points, training_s = [], 0.0
    for target in (0, *frames_points):
        start = time.perf_counter()
        while trained[0].frames < target:
            lockstep_update(trained)
        training_s += time.perf_counter() - start
        if states_dir is not None:
            torch.save([trainer.state_dict() for trainer in trained], states_path(states_dir, env_id, target))
        points.append(measure_point(trained, algo, env_id, seconds, repeats, precision))
    return {"algo": algo, "env_id": env_id, "seeds": seeds, "precision": precision, "points": points,
            "training_group_s": training_s, "gemm_peak_gflops": gemm_peak_gflops()}


def states_path(states_dir: str, env_id: str, frames: int) -> Path:
    return Path(states_dir) / f"{env_id}-{frames}.pt"


def measure_trained_batch(algo: str, env_ids: list[str], seeds: int, frames_points: list[int], seconds: float,
                          repeats: int, states_dir: str, precision: str = "fp32") -> dict:
    """Frames/s of one batch of every map's trained group together, as a grid's worker trains
    one algorithm's runs on several maps (`igx.agents.config.batch_key`), at frame 0 and each of
    `frames_points`: the states `measure_trained_group` saved there, each run continuing exactly
    where its own group was (networks, Adam, environments, generators)."""
    points = []
    for target in (0, *frames_points):
        batch = []
        for env_id in env_ids:
            group = build_trainers(algo, seeds, precision, env_id, frames=target + 2**30)
            for trainer, state in zip(group, torch.load(states_path(states_dir, env_id, target), weights_only=False)):
                trainer.load_state_dict(state)
            batch += group
        points.append({"frames": target, "distinct_inputs": timed_windows(lambda: lockstep_update(batch), seconds, repeats)})
        for trainer in batch:
            trainer.close()
    return {"algo": algo, "env_ids": env_ids, "seeds_per_map": seeds, "runs": seeds * len(env_ids), "points": points}


def run_average(points: list[dict], frames: int, mode: str = "distinct_inputs") -> float:
    """The frames/s over a run of `frames` frames: seconds per frame interpolated linearly between
    the measured points (held flat past the last), averaged over the run."""
    return 1.0 / mean_over_run([(p["frames"], 1.0 / p[mode]["median"]) for p in points], frames)


def evaluation_seconds(points: list[dict], frames: int) -> float:
    """One evaluation's seconds averaged over a run, from the trained policies' measured costs."""
    return mean_over_run([(p["frames"], min(p["evaluation_s"])) for p in points], frames)


def checkpoint_cost(points: list[dict], frames: int) -> float:
    """One checkpoint's seconds averaged over a run, from the trained runs' measured costs."""
    return mean_over_run([(p["frames"], min(p["checkpoint_s"])) for p in points], frames)


def mean_over_run(values: list[tuple[int, float]], frames: int) -> float:
    """The mean over [0, frames] of a quantity measured at (frame, value) points, linear between
    them and flat outside them."""
    known = sorted(values)
    known = [(0, known[0][1])] * (known[0][0] > 0) + known + [(frames, known[-1][1])] * (known[-1][0] < frames)
    area = 0.0
    for (f0, v0), (f1, v1) in zip(known, known[1:]):
        lo, hi = max(f0, 0), min(f1, frames)
        if hi > lo:
            at = lambda f: v0 + (v1 - v0) * (f - f0) / (f1 - f0)  # noqa: E731
            area += (hi - lo) * (at(lo) + at(hi)) / 2
    return area / frames
