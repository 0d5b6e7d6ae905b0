"""Hours for the full Minigrid Figure-2 grid on this machine, from the measured speeds.

The grid: every Minigrid map x the nine Figure-2 algorithms x 10 seeds x the configured frame
budget (2^20), run by `igx run` with `--jobs` = the usable cores, one torch thread per worker.
Assumptions, stated in the output too: every map trains at late_explore's measured speed (the
network dominates an update; the env is a small share); each job runs on a core of its own at
the speed the bench measured with one 10-seed worker per core side by side (cores share caches
and memory bandwidth, which a Minigrid update leans on); an evaluation costs what it was measured to cost on late_explore,
scaled by the map's time limit for the time-limit bound (a 7x7 map's episodes end at 98 steps,
late_explore's at 162). A run takes as many evaluations as the training loop's schedule gives it
(`igx.agents.loop.evaluation_frames`: frame 0, every eval_every, the last frame; 129 for 2^20
frames every 8192).
"""

from __future__ import annotations

SECONDS_PER_HOUR = 3600.0
SEEDS = 10


def algorithm_speeds(measured: dict[str, float], figure2: list[str],
                     relative: set[str] = frozenset()) -> dict[str, dict]:
    """frames/s of every Figure-2 algorithm, and where each figure comes from.

    Measured ones are used as they are (`relative`: those measured as a ratio to PPO's speed in
    alternating windows, times PPO's one-run speed); Teacher Distill then PPO runs Teacher Distill's stream
    for `distill_fraction` of its frames and PPO's after, so its time per frame is theirs mixed
    in that proportion; an algorithm not measured takes PPO's speed (ELF's, for ELF).
    """
    from igx.agents.config import resolve

    speeds = {}
    for algo in figure2:
        if algo in relative:
            speeds[algo] = {"fps": measured[algo], "source": "measured: its speed over PPO's, alternating windows, x PPO's"}
        elif algo in measured:
            speeds[algo] = {"fps": measured[algo], "source": "measured"}
        elif algo == "teacher_distill_ppo" and "teacher_distill" in measured:
            share = float(resolve(algo, "late_explore", "minigrid", {}).config["distill_fraction"])
            seconds_per_frame = share / measured["teacher_distill"] + (1 - share) / measured["ppo"]
            speeds[algo] = {"fps": 1.0 / seconds_per_frame,
                            "source": f"derived: {share:g} Teacher Distill + {1 - share:g} PPO, both measured"}
        else:
            speeds[algo] = {"fps": measured["ppo"], "source": "PPO's measured speed stands in"}
    return speeds


def grid_hours(speeds: dict[str, dict], evaluation: dict, jobs: int, grouped_factor: float,
               best: tuple[str, float] | None = None, sharing: float = 1.0, worker: dict | None = None,
               batch: int = SEEDS) -> dict:
    """Projected wall hours of the grid, without evaluations and with the paper's schedule: one
    run a worker in fp32, batches of `batch` runs a worker in fp32 (`grouped_factor`: their
    measured speed over one run's; 20: one algorithm's runs on two maps), and `best` = (mode,
    factor), the fastest mode measured; each of the `jobs` workers at `sharing` times one
    worker's speed alone (measured with them all side by side). Where `worker` holds a worker's
    measured costs (`bookkeeping_seconds`), every figure books them too: what the grid's workers
    spend besides training and evaluating."""
    train, eval_untrained, eval_bound, eval_trained = grid_seconds(speeds, evaluation)
    mode, factor = best or (f"fp32, --batch-seeds {batch}", grouped_factor)

    one, grouped = 1, batch
    best_seeds = batch if "--batch-seeds" in mode else 1
    # the bookkeeping of each way the figures run the grid, computed once
    bookkeeping = {(seeds, evaluations): bookkeeping_seconds(speeds, worker, seeds, evaluations)
                   for seeds in {one, grouped, best_seeds} for evaluations in (False, True)} if worker else {}

    def hours(seconds: float, seeds_per_worker: int, evaluations: bool) -> float:
        if worker:
            extra, flushing = bookkeeping[seeds_per_worker, evaluations]
            seconds = (seconds + extra) / (1.0 - flushing)
        return seconds / (jobs * sharing) / SECONDS_PER_HOUR

    figures = {
        "without_eval": hours(train, one, False),
        "with_eval_untrained_policy": hours(train + eval_untrained, one, True),
        "with_eval_time_limit_bound": hours(train + eval_bound, one, True),
        f"batch_seeds_{batch}_without_eval": hours(train / grouped_factor, grouped, False),
        f"batch_seeds_{batch}_with_eval_time_limit_bound": hours(train / grouped_factor + eval_bound, grouped, True),
        "best_mode": mode,
        "best_without_eval": hours(train / factor, best_seeds, False),
        "best_with_eval_untrained_policy": hours(train / factor + eval_untrained, best_seeds, True),
        "best_with_eval_time_limit_bound": hours(train / factor + eval_bound, best_seeds, True),
    }
    if eval_trained is not None:
        figures.update({
            "with_eval_trained_policies": hours(train + eval_trained, one, True),
            f"batch_seeds_{batch}_with_eval_trained_policies": hours(train / grouped_factor + eval_trained, grouped,
                                                                      True),
            "best_with_eval_trained_policies": hours(train / factor + eval_trained, best_seeds, True),
        })
    return figures


def bookkeeping_seconds(speeds: dict[str, dict], worker: dict, seeds_per_worker: int,
                        evaluations: bool) -> tuple[float, float]:
    """What the grid's workers spend besides training and evaluating, from a worker's measured
    costs (`igx.bench.worker_costs`, and `checkpoint_s`: one checkpoint's files, measured on the
    trained policies): (seconds summed over the grid, the share of a worker's wall its metric
    flushes take). Every run writes its checkpoints' files and records them, records each update
    and (`evaluations`) each evaluation; every worker process starts and builds its group, one a
    batch of `seeds_per_worker` runs; each of a worker's runs flushes its metric rows at most once
    every FLUSH_SECONDS of the worker's wall, the share `seeds_per_worker` flushes take. The
    `igx run` slice (`igx.bench.summary.slice_projection`) books the same costs."""
    from environments.minigrid.maps import MAPS

    per_map = 0.0
    for algo in speeds:
        config = figure2_config(algo)
        per_run = (checkpoints_per_run(config) * (worker["checkpoint_s"] + worker["checkpoint_record_s"])
                   + updates_per_run(config) * worker["update_record_s"]
                   + (evaluations_per_run(config) * worker["evaluation_write_s"] if evaluations else 0.0))
        per_map += SEEDS * per_run + SEEDS / seeds_per_worker * (worker["worker_start_s"] + worker["group_build_s"])
    flushing = min(0.5, flush_share(seeds_per_worker, worker["flush_write_s"]))  # a registry far too slow: capped
    return len(MAPS) * per_map, flushing


def flush_share(runs: int, flush_write_s: float) -> float:
    """The share of a worker's wall that `runs` runs' metric flushes take: each flushes at most
    once every FLUSH_SECONDS (`igx.runs.sink`), each flush `flush_write_s`."""
    from igx.runs.sink import FLUSH_SECONDS

    return runs * flush_write_s / FLUSH_SECONDS


def evaluations_per_run(config: dict) -> int:
    """Evaluations a run of `config` takes, counted by the training loop's own schedule (frame 0,
    every eval_every, the last frame), so the projection and the loop cannot disagree."""
    from igx.agents.loop import evaluation_frames

    return len(evaluation_frames(config))


def updates_per_run(config: dict) -> int:
    """Updates a run of `config` takes: its frames in updates of `frames_per_update`, the last one
    whole."""
    from igx.agents import spec
    from igx.agents.config import frames_per_update

    return -(-config["frames"] // frames_per_update(spec.get_algorithm(config["algo"]), config))


def checkpoints_per_run(config: dict) -> int:
    """Checkpoints a run of `config` writes: every CHECKPOINT_EVERY_UPDATES updates and at its
    end (`igx.agents.loop.after_update`), counted by the same rule."""
    from igx.agents.config import CHECKPOINT_EVERY_UPDATES

    updates = updates_per_run(config)
    return updates // CHECKPOINT_EVERY_UPDATES + (updates % CHECKPOINT_EVERY_UPDATES != 0)


def figure2_config(algo: str) -> dict:
    """The resolved configuration of a Figure-2 Minigrid run of `algo` (the defaults)."""
    from igx.agents.config import resolve

    return resolve(algo, "late_explore", "minigrid", {}).config


def grid_seconds(speeds: dict[str, dict], evaluation: dict) -> tuple[float, float, float, float | None]:
    """One worker's seconds for the whole grid: training, and evaluation at the initial network's
    cost, at the time-limit bound and, where the bench trained policies (`trained_policies_s`: one
    evaluation averaged over a run and over the maps it trained), at their measured cost for every
    map alike (None where it trained none): the estimate between the bounds, as policies' episodes
    lengthen or shorten while they learn (see the facts)."""
    from environments.minigrid.maps import MAPS
    from igx.agents.config import TRAINING_DEFAULTS

    frames = int(TRAINING_DEFAULTS["frames"])
    evaluations = SEEDS * sum(evaluations_per_run(figure2_config(algo)) for algo in speeds)  # a map's
    train_seconds_per_map = sum(SEEDS * frames / s["fps"] for s in speeds.values())
    reference_steps = evaluation["max_steps"]
    eval_bound_per_map = [evaluation["time_limit_bound_s"] * spec.max_steps / reference_steps for spec in MAPS.values()]
    train = len(MAPS) * train_seconds_per_map
    eval_untrained = len(MAPS) * evaluations * evaluation["untrained_policy_s"]
    eval_bound = sum(evaluations * seconds for seconds in eval_bound_per_map)
    trained_cost = evaluation.get("trained_policies_s")
    eval_trained = None if trained_cost is None else len(MAPS) * evaluations * trained_cost
    return train, eval_untrained, eval_bound, eval_trained


def grid_facts(speeds: dict[str, dict], jobs: int, sharing: float = 1.0, worker: dict | None = None,
               batch: int = SEEDS, batch_measured: str | None = None) -> dict:
    """The grid's facts and the projection's assumptions; `batch`: runs a worker of the batched
    figures, `batch_measured`: what measured its speed (None: the 10-seed groups')."""
    from environments.minigrid.maps import MAPS
    from igx.agents.config import TRAINING_DEFAULTS

    return {
        "maps": len(MAPS), "algorithms": len(speeds), "seeds": SEEDS,
        "runs": len(MAPS) * len(speeds) * SEEDS, "frames_per_run": int(TRAINING_DEFAULTS["frames"]),
        "eval_every": int(TRAINING_DEFAULTS["eval_every"]), "eval_episodes": int(TRAINING_DEFAULTS["eval_episodes"]),
        "evaluations_per_run": {algo: evaluations_per_run(figure2_config(algo)) for algo in speeds},
        "jobs": jobs, "sharing_factor": sharing, "batch": batch,
        "assumptions": [
            "every map trains at late_explore's measured frames/s",
            f"--jobs {jobs} workers, one core and one torch thread each (an otherwise idle machine), each at "
            f"{sharing:.3f}x the speed of one alone: the 10-seed group's measured with {jobs} side by side"
            if jobs > 1 else "one worker, one core and one torch thread (an otherwise idle machine)",
            "evaluation: 'untrained_policy' is the measured cost with the initial network (short episodes), "
            "'time_limit_bound' every episode running to the map's time limit (the costliest possible); "
            "a trained policy lies between; 'trained_policies' the cost measured on the bench's trained "
            "policies (late_explore and open, averaged over a run), for every map",
            f"batch_seeds_{batch} and best: training time scaled by the measured speed of a worker's batch of "
            f"{batch} PPO runs trained together in one process (best: the fastest precision measured) relative "
            "to one fp32 run, for every algorithm alike; "
            + (f"the fp32 batch's speed is the run average of {batch_measured}, for every map"
               if batch_measured else
               f"where the bench measured trained policies (trained_policies), the fp32 {SEEDS}-seed speed is "
               "their run average over late_explore and open, for every map")
            + f"; the bf16 batch's speed is that times the bf16 {SEEDS}-seed group's measured ratio to the fp32 "
            "group's on fresh policies",
            "every figure books what the workers spend besides training and evaluating, at a worker's measured "
            "costs: each run's checkpoint files and records, update records and (with evaluations) evaluation "
            "records, each worker's start, its metric flushes"
            if worker else "the workers' checkpoints, registry writes and starts are not booked (not measured)",
        ],
        "bookkeeping": worker or {},
    }
