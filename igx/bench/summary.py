"""From the children's raw results to the named comparisons `igx bench --json` prints.

Every figure is the median of its repetitions; every ratio against SB3 divides two medians
measured in this same invocation, on the same pinned core.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata

from igx.bench import projection
from igx.bench.runner import GROUP_SEEDS, VIZDOOM_LEVERS, BenchOptions, options_json, usable_cores
from igx.bench.timing import finite_ratio, median
from igx.cpu import ISA_CAPS, cpu_model

ELF_REFERENCE = "SB3 has no ELF: ELF's ratio is against SB3 PPO, the nearest reference point"
PACKAGES = ("igx", "torch", "numpy", "gymnasium", "minigrid", "stable-baselines3")


def fps(result: dict) -> float:
    return float(result["fps"]["median"])


def cpu_fps(result: dict) -> float:
    return float(result["fps"]["cpu_median"])


def samples(**results: dict) -> dict:
    return {name: {"wall": r["fps"]["samples"], "cpu_time": r["fps"]["cpu_samples"]} for name, r in results.items()}


def training_comparisons(results: dict[str, dict]) -> dict:
    one, sb3, grouped, elf = (results[k] for k in ("ppo/igx", "ppo/sb3", "ppo/igx_grouped", "elf/igx"))
    return {
        "ppo": {"igx_fps": fps(one), "sb3_fps": fps(sb3), "ratio_vs_sb3": finite_ratio(fps(one), fps(sb3)),
                "igx_fps_cpu_time": cpu_fps(one), "sb3_fps_cpu_time": cpu_fps(sb3),
                "ratio_vs_sb3_cpu_time": finite_ratio(cpu_fps(one), cpu_fps(sb3)),
                "samples": samples(igx=one, sb3=sb3)},
        f"ppo_grouped_{GROUP_SEEDS}": {
            "seeds": GROUP_SEEDS, "igx_fps": fps(grouped), "igx_fps_per_seed": fps(grouped) / GROUP_SEEDS,
            "sb3_fps": fps(sb3), "ratio_vs_sb3": finite_ratio(fps(grouped), fps(sb3)),
            "ratio_vs_igx_one_run": finite_ratio(fps(grouped), fps(one)),
            "igx_fps_cpu_time": cpu_fps(grouped), "ratio_vs_sb3_cpu_time": finite_ratio(cpu_fps(grouped), cpu_fps(sb3)),
            "ratio_vs_igx_one_run_cpu_time": finite_ratio(cpu_fps(grouped), cpu_fps(one)),
            "samples": samples(igx=grouped),
        },
        "elf": {"igx_fps": fps(elf), "sb3_ppo_fps": fps(sb3), "ratio_vs_sb3_ppo": finite_ratio(fps(elf), fps(sb3)),
                "ratio_vs_igx_ppo": finite_ratio(fps(elf), fps(one)), "igx_fps_cpu_time": cpu_fps(elf),
                "ratio_vs_sb3_ppo_cpu_time": finite_ratio(cpu_fps(elf), cpu_fps(sb3)), "reference": ELF_REFERENCE,
                "samples": samples(igx=elf)},
    }


def bf16_comparisons(results: dict[str, dict]) -> dict:
    """The bf16 figures, where they were measured (a CPU with bf16 matrix units)."""
    if "ppo/igx_bf16" not in results:
        return {}
    one, grouped, sb3, fp32 = (results[k] for k in ("ppo/igx_bf16", "ppo/igx_grouped_bf16", "ppo/sb3", "ppo/igx"))
    fp32_grouped = results["ppo/igx_grouped"]
    return {
        "ppo_bf16": {"igx_fps": fps(one), "sb3_fps": fps(sb3), "ratio_vs_sb3": finite_ratio(fps(one), fps(sb3)),
                     "ratio_vs_igx_fp32": finite_ratio(fps(one), fps(fp32)), "igx_fps_cpu_time": cpu_fps(one),
                     "ratio_vs_sb3_cpu_time": finite_ratio(cpu_fps(one), cpu_fps(sb3)), "samples": samples(igx=one)},
        f"ppo_grouped_{GROUP_SEEDS}_bf16": {
            "seeds": GROUP_SEEDS, "igx_fps": fps(grouped), "igx_fps_per_seed": fps(grouped) / GROUP_SEEDS,
            "sb3_fps": fps(sb3), "ratio_vs_sb3": finite_ratio(fps(grouped), fps(sb3)),
            "ratio_vs_igx_one_run_fp32": finite_ratio(fps(grouped), fps(fp32)),
            "ratio_vs_igx_grouped_fp32": finite_ratio(fps(grouped), fps(fp32_grouped)),
            "igx_fps_cpu_time": cpu_fps(grouped), "ratio_vs_sb3_cpu_time": finite_ratio(cpu_fps(grouped), cpu_fps(sb3)),
            "samples": samples(igx=grouped),
        },
    }


def precision_summary(options: BenchOptions) -> dict:
    from igx.cpu import BF16_FLAGS, bf16_units

    units = bf16_units()
    if options.isa != "native":
        line = f"bf16 unavailable: --isa {options.isa} caps every measurement below this CPU's bf16 units"
        return {"measured": ["fp32"], "bf16_units": units, "bf16": line}
    if options.bf16:
        line = f"bf16 measured on this CPU's {', '.join(units)} units (igx run --precision bf16)"
    elif units:
        line = "bf16 not measured (--precision fp32 was asked)"
    else:
        line = (f"bf16 unavailable: this CPU has no bf16 matrix units ({' or '.join(BF16_FLAGS)}), "
                "so only fp32 is reported")
    return {"measured": ["fp32", "bf16"] if options.bf16 else ["fp32"], "bf16_units": units, "bf16": line}


def time_shares(results: dict[str, dict]) -> dict:
    labels = {"ppo_igx": "profile/ppo/igx", f"ppo_igx_grouped_{GROUP_SEEDS}": "profile/ppo/igx_grouped",
              "ppo_sb3": "profile/ppo/sb3", "elf_igx": "profile/elf/igx"}
    return {name: {k: v for k, v in results[label].items() if k not in ("process", "algo", "seeds", "precision")}
            for name, label in labels.items()}


def evaluation_summary(result: dict) -> dict:
    return {
        "episodes": result["episodes"], "max_steps": result["max_steps"],
        "untrained_policy_s": median(result["untrained_policy"]["seconds"]),
        "untrained_policy_episode_length": result["untrained_policy"]["episode_length_mean"],
        "time_limit_bound_s": median(result["time_limit_bound"]["seconds"]),
        "time_limit_bound_episode_length": result["time_limit_bound"]["episode_length_mean"],
    }


def measured_algorithm_speeds(results: dict[str, dict]) -> dict[str, float]:
    """One run's frames/s of each algorithm measured. An algorithm measured against PPO
    (`ratio_to_against`, alternating windows) stands at PPO's one-run speed times that ratio: the
    projection divides these by PPO's one-run speed (its 10-seed factor), so each algorithm's
    share rests on a ratio of one spell, not on two windows minutes apart."""
    one_run = fps(results["ppo/igx"])
    speeds = {"ppo": one_run, "elf": fps(results["elf/igx"])}
    for label, result in results.items():
        if label.startswith("algo/"):
            ratio = result.get("ratio_to_against")
            speeds[label.split("/", 1)[1]] = one_run * ratio if ratio is not None else fps(result)
    return speeds


def relative_algorithms(results: dict[str, dict]) -> set[str]:
    return {label.split("/", 1)[1] for label, r in results.items() if label.startswith("algo/") and "ratio_to_against" in r}


def trained_summary(results: dict[str, dict]) -> dict:
    """Per map: the group's frames/s at each training point with both distinct-input levers, with
    the minibatches' only (no acting table) and with neither, its distinct inputs per minibatch,
    and the frames/s averaged over a run."""
    from igx.agents.config import TRAINING_DEFAULTS
    from igx.bench.trained import MODES, checkpoint_cost, evaluation_seconds, run_average

    frames = int(TRAINING_DEFAULTS["frames"])
    summary = {}
    for label, result in results.items():
        if not label.startswith("trained/"):
            continue
        points = [{"frames": p["frames"], "distinct_inputs_per_minibatch": p["distinct_inputs_per_minibatch"],
                   "minibatch_size": p["minibatch_size"], **{f"{mode}_fps": p[mode]["median"] for mode in MODES},
                   "distinct_inputs_speedup": finite_ratio(p["distinct_inputs"]["median"], p["every_row"]["median"]),
                   "acting_table_speedup": finite_ratio(p["distinct_inputs"]["median"], p["acting_every_row"]["median"]),
                   "evaluation_s": min(p["evaluation_s"]), "evaluation_episode_length": p["evaluation_episode_length"],
                   "checkpoint_s": min(p["checkpoint_s"]),
                   **point_arithmetic(p, result.get("gemm_peak_gflops"))}
                  for p in result["points"]]
        summary[result["env_id"]] = {
            "seeds": result["seeds"], "points": points, "training_group_s": result["training_group_s"],
            "run_average_fps": {mode: run_average(result["points"], frames, mode) for mode in MODES},
            "run_average_evaluation_s": evaluation_seconds(result["points"], frames),
            "run_average_checkpoint_s": checkpoint_cost(result["points"], frames),
        }
    return summary


def trained_batch_summary(results: dict[str, dict]) -> dict | None:
    """The trained groups as one batch (`igx.bench.trained.measure_trained_batch`): its frames/s at
    each point, each against the maps' own groups' mean there, and over a run; None where the
    bench did not measure it."""
    from igx.agents.config import TRAINING_DEFAULTS
    from igx.bench.runner import TRAINED_BATCH
    from igx.bench.trained import run_average

    result = results.get(TRAINED_BATCH)
    if result is None:
        return None
    frames = int(TRAINING_DEFAULTS["frames"])
    groups = {env: results[f"trained/{env}"] for env in result["env_ids"]}

    def groups_at(index: int) -> float:
        return sum(g["points"][index]["distinct_inputs"]["median"] for g in groups.values()) / len(groups)

    points = [{"frames": p["frames"], "fps": p["distinct_inputs"]["median"],
               "over_the_maps_groups": finite_ratio(p["distinct_inputs"]["median"], groups_at(index))}
              for index, p in enumerate(result["points"])]
    average = run_average(result["points"], frames)
    maps_average = sum(run_average(g["points"], frames) for g in groups.values()) / len(groups)
    return {"env_ids": result["env_ids"], "runs": result["runs"], "seeds_per_map": result["seeds_per_map"],
            "points": points, "run_average_fps": average,
            "run_average_over_the_maps_groups": finite_ratio(average, maps_average)}


def point_arithmetic(point: dict, peak_gflops: float | None) -> dict:
    """A trained point's counted arithmetic against this core's product peak (`igx.bench.arithmetic`)."""
    if "arithmetic" not in point or not peak_gflops:
        return {}
    from igx.bench.arithmetic import ceiling

    return {"arithmetic": ceiling(point["arithmetic"]["mflop_per_frame"], peak_gflops, point["distinct_inputs"]["median"])}


def vizdoom_arithmetic(results: dict[str, dict]) -> dict:
    """ELF's counted arithmetic a frame against this core's product peak, per precision measured:
    the most frames/s the arithmetic allows, learning alone and with the engines' stepping on the
    same core, beside the measured speed."""
    from igx.bench.arithmetic import ceiling

    counted = results.get("vizdoom/arithmetic")
    if counted is None:
        return {}
    env_steps = results["vizdoom/env_steps"]["steps_per_s_per_core"]
    measured = {"fp32": results["vizdoom/elf"], "bf16": results.get("vizdoom/elf_bf16")}
    return {"arithmetic": {
        "mflop_per_frame": counted["mflop_per_frame"],
        "gflop_per_update_by_op": {op: flops / 1e9 for op, flops in counted["by_op"].items()},
        **{precision: ceiling(counted["mflop_per_frame"], peak, fps(measured[precision]), env_steps)
           for precision, peak in counted["gemm_peak_gflops"].items() if measured.get(precision) is not None},
    }}


def slice_projection(trained: dict, worker: dict | None = None, batch: dict | None = None) -> dict:
    """The projected wall time of one real slice, `igx run --algo ppo --env late_explore --seeds 10
    --jobs 1` (one worker trains the 10-seed group, as the bench's group measurements do), or with
    `batch` (`trained_batch_summary`) `igx run --algo ppo --env late_explore --env open --seeds 10
    --jobs 1` (one worker trains the 20 runs as one batch, as the grid's workers do): training at
    the run-average speed, then every evaluation of every run at its map's trained policies'
    run-average cost, every checkpoint's files, and where `worker` (`igx.bench.worker_costs`) is
    measured, the worker's start, its runs' build (scaled from the measured group's size) and its
    registry writes; to check against a measured run. (`--jobs 2` would split the runs into two
    workers: another measurement.)"""
    from igx.agents.config import TRAINING_DEFAULTS

    env_ids = batch["env_ids"] if batch else ["late_explore"]
    if any(env not in trained for env in env_ids):
        return {}
    frames, seeds = int(TRAINING_DEFAULTS["frames"]), trained[env_ids[0]]["seeds"]
    runs = seeds * len(env_ids)
    speed = batch["run_average_fps"] if batch else trained["late_explore"]["run_average_fps"]["distinct_inputs"]
    config = projection.figure2_config("ppo")
    training_s = runs * frames / speed
    evaluations, checkpoints = projection.evaluations_per_run(config), projection.checkpoints_per_run(config)
    evaluation_s = sum(seeds * evaluations * trained[env]["run_average_evaluation_s"] for env in env_ids)
    checkpoint_s = sum(seeds * checkpoints * trained[env]["run_average_checkpoint_s"] for env in env_ids)
    booked = {"training_s": training_s, "evaluation_s": evaluation_s, "checkpoint_s": checkpoint_s}
    not_booked = "the worker's start and its registry writes (metric rows, heartbeats)"
    if worker:
        not_booked = "the `igx run` process's own start, and waits on the registry when other writes hold it"
        busy = training_s + evaluation_s + checkpoint_s  # a flush at most once a period, each run
        booked["start_s"] = worker["worker_start_s"] + worker["group_build_s"] * runs / worker.get("seeds", runs)
        booked["registry_s"] = (runs * (evaluations * worker["evaluation_write_s"]
                                        + checkpoints * worker["checkpoint_record_s"]
                                        + projection.updates_per_run(config) * worker["update_record_s"])
                                + busy * projection.flush_share(runs, worker["flush_write_s"]))
    maps = " ".join(f"--env {env}" for env in env_ids)
    return {"command": f"igx run --algo ppo {maps} --seeds {seeds} --jobs 1", "runs": runs, **booked,
            "projected_wall_s": sum(booked.values()), "not_booked": not_booked}


def worker_costs_summary(results: dict[str, dict]) -> dict:
    """The worker's measured costs (igx.bench.worker_costs), without their samples and process facts."""
    costs = results.get("worker_costs", {})
    return {key: value for key, value in costs.items() if key not in ("samples", "process")}


def side_by_side_summary(results: dict[str, dict]) -> dict:
    """The 10-seed group's speed with one worker per usable core at once against one alone, timed
    right before: `factor`, each worker's mean speed over the lone one's, at most 1 (sharing caches
    and memory cannot speed a worker up: a figure over 1 is the host's drift between the two), is
    what the grid projection takes each of its `--jobs` workers to run at."""
    together = results.get("ppo/igx_grouped_side_by_side")
    if together is None:
        return {"workers": 1, "factor": 1.0, "measured": False}
    each = [fps(worker) for worker in together["workers"]]
    alone = fps(results["ppo/igx_grouped"])
    ratio = finite_ratio(sum(each) / len(each), alone)
    return {"workers": len(each), "cores": together["cores"], "fps_each": each, "fps_total": sum(each),
            "alone_fps": alone, "ratio": ratio, "factor": min(1.0, ratio), "measured": True,
            "peak_rss_mb": [worker["process"]["peak_rss_mb"] for worker in together["workers"]]}


def projection_summary(results: dict[str, dict], evaluation: dict, jobs: int, trained: dict,
                       batch: dict | None = None) -> dict:
    """The grid's projected hours. The batched figures take a worker's default batch
    (`DEFAULT_BATCH_SEEDS` runs: one algorithm's runs on two maps) at the trained batch's
    run-average speed (`batch`), or, where that was not measured, the 10-seed groups' (trained
    policies' run average, else the fresh group's)."""
    from igx.agents.config import DEFAULT_BATCH_SEEDS
    from igx.agents.spec import figure2_ids

    speeds = projection.algorithm_speeds(measured_algorithm_speeds(results), figure2_ids(),
                                         relative=relative_algorithms(results))
    one_run = fps(results["ppo/igx"])
    fresh_grouped = grouped = fps(results["ppo/igx_grouped"])
    runs, measured_by = GROUP_SEEDS, None
    if trained:  # the group's speed over a whole run, from trained policies' rollouts
        grouped = sum(t["run_average_fps"]["distinct_inputs"] for t in trained.values()) / len(trained)
    if batch:  # a worker's batch as the grid's workers train it, over a whole run
        grouped, runs = batch["run_average_fps"], DEFAULT_BATCH_SEEDS
        measured_by = (f"the bench's trained {' and '.join(batch['env_ids'])} groups as one batch of "
                       f"{batch['runs']} runs")
    modes = {"fp32, one run a worker": 1.0,
             f"fp32, --batch-seeds {runs}": finite_ratio(grouped, one_run)}
    if "ppo/igx_grouped_bf16" in results:
        modes["bf16, one run a worker"] = finite_ratio(fps(results["ppo/igx_bf16"]), one_run)
        # measured on fresh policies, as fp32's fresh group: over a run, bf16's group keeps its
        # ratio to fp32's (the trained policies are measured in fp32 only)
        bf16_over_fp32 = finite_ratio(fps(results["ppo/igx_grouped_bf16"]), fresh_grouped)
        modes[f"bf16, --batch-seeds {runs}"] = bf16_over_fp32 * finite_ratio(grouped, one_run)
    best = max(modes.items(), key=lambda item: item[1])
    grouped_factor = modes[f"fp32, --batch-seeds {runs}"]
    costs = [t["run_average_evaluation_s"] for t in trained.values() if "run_average_evaluation_s" in t]
    if costs:  # an evaluation as trained policies cost it, averaged over a run and the maps trained
        evaluation = {**evaluation, "trained_policies_s": sum(costs) / len(costs)}
    sharing = side_by_side_summary(results)["factor"] if jobs > 1 else 1.0
    worker = grid_worker_costs(results, trained)
    return {"algorithms_fps": speeds,
            "projection_hours": projection.grid_hours(speeds, evaluation, jobs, grouped_factor, best, sharing, worker,
                                                      batch=runs),
            "projection": projection.grid_facts(speeds, jobs, sharing, worker, batch=runs, batch_measured=measured_by)}


def grid_worker_costs(results: dict[str, dict], trained: dict) -> dict | None:
    """A worker's measured costs with one checkpoint's files at the trained policies' run-average
    cost (averaged over the maps trained), as the projection books them for every run; None
    where either was not measured (the projection then books training and evaluation only)."""
    worker = worker_costs_summary(results)
    costs = [t["run_average_checkpoint_s"] for t in trained.values() if "run_average_checkpoint_s" in t]
    if not worker or not costs:
        return None
    return {**worker, "checkpoint_s": sum(costs) / len(costs)}


def versions() -> dict:
    found = {}
    for package in PACKAGES:
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "not installed as a distribution"
    import igx
    import torch

    found["igx"] = igx.__version__  # a source checkout has no distribution metadata

    found["torch"] = torch.__version__  # the imported build (its local tag says cpu / cuda)
    return {"python": platform.python_version(), **found, "platform": platform.platform(), "cpu": cpu_model()}


def threads(options: BenchOptions, results: dict[str, dict]) -> dict:
    processes = [r["process"] for r in results.values()]
    return {
        "torch_threads_per_measurement": sorted({p["torch_threads"] for p in processes}),
        "torch_interop_threads_per_measurement": sorted({p["torch_interop_threads"] for p in processes}),
        "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "pinned_core": options.core,
        "usable_cores": len(usable_cores()), "machine_cores": os.cpu_count(),
        "one_measurement_at_a_time": True,
        "isa": options.isa, "isa_environment": ISA_CAPS[options.isa],
        "cpu_capability_per_measurement": sorted({p.get("cpu_capability", "not reported") for p in processes}),
        "flush_denormal": {label: r["process"]["flush_denormal"] for label, r in results.items()},
        "allocator_keeps_freed_memory": {label: r["process"].get("allocator_keeps_freed_memory", False)
                                         for label, r in results.items()},
    }


def summarise(results: dict[str, dict], options: BenchOptions) -> dict:
    evaluation = evaluation_summary(results["evaluation"])
    trained = trained_summary(results)
    batch = trained_batch_summary(results)
    alone = {label: r for label, r in results.items() if "process" in r}  # one child each
    return {
        **training_comparisons(results),
        **bf16_comparisons(results),
        "env_steps": results["env_steps"]["by_n"],
        "time_shares": time_shares(results),
        "peak_rss_mb": {label: r["process"]["peak_rss_mb"] for label, r in alone.items()},
        "measurement_wall_s": {label: r["process"]["wall_s"] for label, r in alone.items()},
        "side_by_side": side_by_side_summary(results),
        "evaluation": evaluation,
        "trained_policies": trained,
        "trained_batch": batch,
        "worker_costs": worker_costs_summary(results),
        "slice_projection": slice_projection(trained, results.get("worker_costs")),
        "batch_slice_projection": slice_projection(trained, results.get("worker_costs"), batch) if batch else {},
        **projection_summary(results, evaluation, jobs=len(usable_cores()), trained=trained, batch=batch),
        "precision": precision_summary(options),
        "versions": versions(),
        "threads": threads(options, alone),
        "options": options_json(options),
    }


def vizdoom_summary(results: dict[str, dict], options: BenchOptions) -> dict:
    """`igx bench --vizdoom`: env steps/s per core and ELF's training frames/s: one worker with
    every lever on, each lever's A/B, bf16 (where measured), two workers side by side."""
    one, side_by_side = results["vizdoom/elf"], results["vizdoom/elf_workers"]
    per_worker = [fps(worker) for worker in side_by_side["workers"]]
    return {"vizdoom": {
        "env_id": one["env_id"],
        "env_steps_per_s_per_core": results["vizdoom/env_steps"]["steps_per_s_per_core"],
        "env_engines": results["vizdoom/env_steps"]["n"],
        "elf_frames_per_update": one["frames_per_update"],
        "elf_one_worker_fps": fps(one),
        "levers": {lever: {"undone": undone, "fps_without": fps(results[f"vizdoom/elf_without_{lever}"]),
                           "speedup": finite_ratio(fps(one), fps(results[f"vizdoom/elf_without_{lever}"]))}
                   for lever, (undone, _) in VIZDOOM_LEVERS.items()},
        **({"elf_one_worker_fps_bf16": fps(results["vizdoom/elf_bf16"]),
            "bf16_speedup": finite_ratio(fps(results["vizdoom/elf_bf16"]), fps(one)),
            "hours_per_run_one_worker_bf16": one_run_hours(results["vizdoom/elf_bf16"])}
           if "vizdoom/elf_bf16" in results else {}),
        "elf_workers": len(per_worker), "elf_workers_cores": side_by_side["cores"],
        "elf_workers_fps_each": per_worker, "elf_workers_fps_total": sum(per_worker),
        "hours_per_run_one_worker": one_run_hours(one),
        "peak_rss_mb": {"one_worker": one["process"]["peak_rss_mb"],
                        "side_by_side": [w["process"]["peak_rss_mb"] for w in side_by_side["workers"]]},
        **vizdoom_arithmetic(results),
    }, "versions": versions(), "threads": threads(options, {k: v for k, v in results.items() if "process" in v}),
        "options": options_json(options)}


def one_run_hours(result: dict) -> float:
    from igx.agents.config import FAMILY_DEFAULTS

    return float(FAMILY_DEFAULTS["vizdoom"]["frames"]) / fps(result) / 3600.0
