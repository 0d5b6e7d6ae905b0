"""igx's side of the benchmark: training frames/s, where an update's time goes, evaluation cost.

Trainers are built exactly as a worker builds them (`Trainer(resolved config, seed)`, the paper's
defaults) and stepped with `update_group`, as `igx.agents.loop.train_group` steps a worker's
batch (a group of seeds: one stacked pass for all); the loop's metric sink, evaluations and
checkpoints are left out here (evaluation is timed on its own, for the projection).

Speed depends on how far training has gone, so timed windows follow a burn-in of updates (the
full benchmark: 32). Within about 20 updates a third of Adam's first moments (those of units
whose gradients went to zero) decay into float32 denormals and stay there; arithmetic on
denormals is slow on x86 (an update gets a fifth to a third slower), so igx's workers, and these
measurements, flush denormals to zero. A run of 2^20 frames spends almost all its updates past
that point, so the burned-in speed is what projects.
"""

from __future__ import annotations

import copy

import torch

from igx.bench.instrument import IGX_SHARES, SectionTimer, igx_sections, profiled_windows
from igx.bench.timing import alternating_windows, run_steps, timed_calls, timed_windows

BENCH_ENV = "late_explore"


def paper_config(algo: str, env_id: str = BENCH_ENV) -> dict:
    """The resolved configuration a run of `algo` on `env_id` trains with: no overrides."""
    import environments
    from igx.agents.config import resolve

    return resolve(algo, env_id, environments.get_env_info(env_id).family, {}).config


def build_trainers(algo: str, seeds: int, precision: str = "fp32", env_id: str = BENCH_ENV,
                   frames: int | None = None) -> list:
    """`seeds` trainers of the paper's configuration (`frames`: another frame budget)."""
    from igx.agents.trainer import Trainer

    config = {**paper_config(algo, env_id), "precision": precision}
    if frames is not None:
        config["frames"] = frames
    return [Trainer(config, seed) for seed in range(seeds)]


def lockstep_update(trainers: list) -> int:
    """One update of the group, as a worker's `train_group` takes it; the frames consumed."""
    from igx.agents.group import update_group

    before = sum(t.frames for t in trainers)
    update_group(trainers)
    return sum(t.frames for t in trainers) - before


def measure_igx_training(algo: str, seeds: int, seconds: float, repeats: int, burn_in: int,
                         precision: str = "fp32", env_id: str = BENCH_ENV, warm_up_update: bool = True,
                         switched_off: tuple[str, ...] = (), against: str | None = None) -> dict:
    """Aggregate frames/s of `seeds` trainers of `algo` (1: one run) trained together in one
    process, after `burn_in` updates (or one warm-up update; none where an update takes minutes).
    `switched_off`: recurrent networks' levers turned off, by the name of their switch on
    `igx.agents.recurrent.RecurrentActorCritic` (`batched_encoder`, `sequence_lstm`,
    `packed_recurrence`, `shared_trunk_features`): a lever's A/B. `against`: a reference
    algorithm, as many of its trainers built and burned in beside them and timed in windows
    alternating with theirs (`against_fps`), and `ratio_to_against`, the median of the rounds'
    ratios: `algo`'s speed relative to the reference's within one spell of the host."""
    if against is not None:
        return measure_against(algo, against, seeds, seconds, repeats, burn_in, precision, env_id)
    from igx.agents.recurrent import RecurrentActorCritic

    for switch in switched_off:
        if not isinstance(getattr(RecurrentActorCritic, switch, None), bool):
            raise ValueError(f"no recurrent lever named {switch!r}")
        setattr(RecurrentActorCritic, switch, False)  # this measuring child only
    trainers = build_trainers(algo, seeds, precision, env_id)

    def warm_up() -> None:
        if burn_in:
            run_steps(lambda: lockstep_update(trainers), burn_in)
        elif warm_up_update:  # one update warms what the process shares (lazy imports, allocator)
            lockstep_update(trainers)

    windows = timed_windows(lambda: lockstep_update(trainers), seconds, repeats, warm_up=warm_up)
    frames_per_update = trainers[0].frames // max(trainers[0].updates, 1)
    for trainer in trainers:
        trainer.close()  # ViZDoom engines are child processes
    return {"algo": algo, "env_id": env_id, "seeds": seeds, "precision": precision, "fps": windows,
            "frames_per_update": frames_per_update, "burn_in_updates": burn_in, "switched_off": list(switched_off)}


def measure_against(algo: str, against: str, seeds: int, seconds: float, repeats: int, burn_in: int,
                    precision: str, env_id: str) -> dict:
    import statistics

    groups = {name: build_trainers(name, seeds, precision, env_id) for name in (algo, against)}
    steps = {name: (lambda group=group: lockstep_update(group)) for name, group in groups.items()}
    for step in steps.values():
        run_steps(step, max(burn_in, 1))
    windows = alternating_windows({against: steps[against], algo: steps[algo]}, seconds, repeats)
    trainer = groups[algo][0]
    return {"algo": algo, "env_id": env_id, "seeds": seeds, "precision": precision, "fps": windows[algo],
            "frames_per_update": trainer.frames // max(trainer.updates, 1), "burn_in_updates": burn_in,
            "switched_off": [], "against": against, "against_fps": windows[against],
            "ratio_to_against": statistics.median(windows[algo]["ratio_samples"])}


def profile_igx_training(algo: str, seconds: float, repeats: int, burn_in: int, precision: str = "fp32",
                         seeds: int = 1) -> dict:
    """Time shares of the updates of one run (or of `seeds` trained together, as a worker's group),
    and ms per update of every timing section (`igx.agents.sections`)."""
    trainers = build_trainers(algo, seeds, precision)
    step = lambda: lockstep_update(trainers)  # noqa: E731
    run_steps(step, max(burn_in, 1))  # untimed: burn-in, or at least a warm-up
    timer = SectionTimer()
    return {"algo": algo, "seeds": seeds, "precision": precision,
            **profiled_windows(timer, step, seconds, repeats, IGX_SHARES, booking=igx_sections)}


def never_ending_copy(network):
    """A copy of `network` that never picks toggle or done, the two actions that end an episode,
    so that every evaluation episode runs to the time limit: the costliest evaluation there is."""
    from environments.minigrid.expert import DONE, TOGGLE

    bounded = copy.deepcopy(network)
    with torch.no_grad():
        bounded.policy_head[-1].bias[[TOGGLE, DONE]] = -1e4  # softmax gives exactly 0 in fp32
    return bounded


def measure_evaluation(repeats: int) -> dict:
    """Seconds per evaluation (the configured eval_episodes, one episode per env, sampled actions)."""
    from igx.agents.evaluate import evaluate

    trainer = build_trainers("ppo", 1)[0]
    bounded = never_ending_copy(trainer.deployed)
    last: dict = {}

    def evaluate_with(network, key):
        last[key] = evaluate(network, trainer.eval_env, trainer.eval_generator, trainer.frames)

    untrained = timed_calls(lambda: evaluate_with(trainer.deployed, "untrained"), repeats)
    time_limit = timed_calls(lambda: evaluate_with(bounded, "time_limit"), repeats)
    return {
        "episodes": last["untrained"].episodes,
        "max_steps": trainer.eval_env.max_steps,
        "untrained_policy": {"seconds": untrained, "episode_length_mean": last["untrained"].episode_length_mean},
        "time_limit_bound": {"seconds": time_limit, "episode_length_mean": last["time_limit"].episode_length_mean},
    }
