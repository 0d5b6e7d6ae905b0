"""Plans the measurements, runs each in its own pinned child process, one after another.

One after another, so that no measurement competes with another for the core; each in a fresh
process, so that none inherits another's allocator state, caches or imported libraries (SB3 is
only ever loaded in SB3's children). The parent only starts children and reads their JSON.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

from igx.cpu import ISA_CAPS, usable_cores

GROUP_SEEDS = 10  # a Figure-2 group: the paper's 10 seeds, trained together by one worker
QUICK = {"repeats": 3, "seconds": 0.5, "burn_in": 0}
FULL = {"repeats": 5, "seconds": 2.0, "burn_in": 32}  # burn-in: see igx.bench.training
ENV_NS = (16, 256)
# The group's update speed measured on policies trained this far (igx.bench.trained), on the maps
# whose policies see the most and the fewest distinct views; --quick: a few updates, to run the path.
TRAINED_ENVS = ("late_explore", "open")
TRAINED_FRAMES = {True: [2**13], False: [2**18, 2**19, 2**20]}
TRAINED_BATCH = "trained_batch"  # the label of the trained groups' batch (not a "trained/" map)
STATES_DIR = "<the run's own temporary directory>"  # replaced by run_all: where trained states pass


@dataclass(frozen=True)
class BenchOptions:
    quick: bool
    repeats: int
    seconds: float  # length of one timed window
    burn_in: int  # untimed training updates before the timed windows
    core: int
    all_algorithms: bool  # measure every Figure-2 algorithm for the projection (else PPO and ELF stand in)
    bf16: bool = False  # also measure PPO with --precision bf16 (one run, and the 10-seed group)
    isa: str = "native"  # a key of igx.cpu.ISA_CAPS: the instruction set every measuring child may use

    @property
    def env_seconds(self) -> float:
        return self.seconds / 2 if self.quick else self.seconds


@dataclass(frozen=True)
class Measurement:
    label: str
    kind: str  # a name in igx.bench.measure.MEASUREMENTS
    params: dict
    title: str  # what the progress line says
    side_by_side: tuple[int, ...] = ()  # the cores to run one child each on, all at once (run_children_together)


def make_options(quick: bool, repeats: int | None, seconds: float | None, burn_in: int | None,
                 core: int | None, bf16: bool = False, isa: str = "native") -> BenchOptions:
    defaults = QUICK if quick else FULL
    return BenchOptions(quick=quick, repeats=repeats or defaults["repeats"], seconds=seconds or defaults["seconds"],
                        burn_in=defaults["burn_in"] if burn_in is None else burn_in,
                        core=usable_cores()[-1] if core is None else core, all_algorithms=not quick, bf16=bf16,
                        isa=isa)


def training(label: str, algo: str, seeds: int, options: BenchOptions, title: str,
             precision: str = "fp32", against: str | None = None) -> Measurement:
    params = {"algo": algo, "seeds": seeds, "precision": precision, **training_window(options)}
    if against is not None:  # timed in windows alternating with `against`'s (training.measure_against)
        params["against"] = against
    return Measurement(label, "igx_training", params, title)


def training_window(options: BenchOptions) -> dict:
    return {"seconds": options.seconds, "repeats": options.repeats, "burn_in": options.burn_in}


def projection_algorithms(options: BenchOptions) -> list[str]:
    """Algorithms measured for the projection, each against PPO in alternating windows (its speed
    relative to PPO's read within one spell: ELF's own figure beside SB3's is timed alone).

    Teacher Distill then PPO is not measured: its two phases are Teacher Distill's and PPO's
    streams, so its speed follows from theirs (``projection.algorithm_speeds``).
    """
    if not options.all_algorithms:
        return []
    from igx.agents.spec import figure2_ids

    return [a for a in figure2_ids() if a not in ("ppo", "teacher_distill_ppo")]


def plan(options: BenchOptions) -> list[Measurement]:
    window = training_window(options)
    measurements = [
        Measurement("env_steps", "env_steps", {"ns": list(ENV_NS), "seconds": options.env_seconds,
                                               "repeats": options.repeats}, "env steps/s (igx vs SyncVectorEnv)"),
        training("ppo/igx", "ppo", 1, options, "PPO, igx, one run"),
        Measurement("ppo/sb3", "sb3_training", window, "PPO, Stable-Baselines3"),
        training("ppo/igx_grouped", "ppo", GROUP_SEEDS, options, f"PPO, igx, {GROUP_SEEDS} seeds together"),
        *side_by_side_groups(options),
        training("elf/igx", "elf", 1, options, "ELF, igx, one run"),
        Measurement("profile/ppo/igx", "igx_profile", {"algo": "ppo", **window},
                    "time shares, PPO, igx"),
        Measurement("profile/ppo/sb3", "sb3_profile", window,
                    "time shares, PPO, Stable-Baselines3"),
        Measurement("profile/elf/igx", "igx_profile", {"algo": "elf", **window},
                    "time shares, ELF, igx"),
        Measurement("profile/ppo/igx_grouped", "igx_profile", {"algo": "ppo", "seeds": GROUP_SEEDS, **window},
                    f"time shares, PPO, igx, {GROUP_SEEDS} seeds together (a worker's default batch)"),
        Measurement("evaluation", "igx_evaluation", {"repeats": options.repeats}, "one evaluation (512 episodes)"),
        Measurement("worker_costs", "igx_worker_costs", {"seeds": 2 if options.quick else GROUP_SEEDS,
                                                         "repeats": options.repeats},
                    "a worker's start and registry writes"),
        *trained_groups(options),
    ]
    if options.bf16:
        measurements += [
            training("ppo/igx_bf16", "ppo", 1, options, "PPO, igx, one run, bf16", "bf16"),
            training("ppo/igx_grouped_bf16", "ppo", GROUP_SEEDS, options,
                     f"PPO, igx, {GROUP_SEEDS} seeds together, bf16", "bf16"),
        ]
    measurements += [training(f"algo/{algo}", algo, 1, options, f"{algo}, igx, one run against PPO's (projection)",
                              against="ppo")
                     for algo in projection_algorithms(options)]
    return measurements


def side_by_side_groups(options: BenchOptions) -> list[Measurement]:
    """The 10-seed group again right after it is timed alone, now one worker per usable core at
    once, as a grid runs them (`--jobs` = the cores): the cores share caches and memory, and a
    Minigrid update moves the whole stack's weights, gradients and moments at every step, so the
    projection takes the workers' speed side by side, not one alone's times the cores. None on a
    machine with one usable core."""
    cores = usable_cores()
    if len(cores) < 2:
        return []
    group = training("ppo/igx_grouped_side_by_side", "ppo", GROUP_SEEDS, options,
                     f"PPO, igx, {GROUP_SEEDS} seeds together, {len(cores)} workers side by side (cores {cores})")
    return [replace(group, side_by_side=tuple(cores))]


def trained_groups(options: BenchOptions) -> list[Measurement]:
    """Each of TRAINED_ENVS' groups trained and timed at its points (their states saved into the
    run's STATES_DIR), then all of them as one batch at the same points, as a grid's worker
    trains one algorithm's runs on two maps (`igx.agents.config.DEFAULT_BATCH_SEEDS`)."""
    points = TRAINED_FRAMES[options.quick]
    seeds = 2 if options.quick else GROUP_SEEDS
    shown = ", ".join(str(p) for p in points)
    groups = [Measurement(f"trained/{env_id}", "igx_trained_group",
                          {"algo": "ppo", "env_id": env_id, "seeds": seeds, "frames_points": points,
                           "seconds": options.seconds, "repeats": options.repeats, "states_dir": STATES_DIR},
                          f"PPO, igx, {seeds} seeds together on {env_id}, policies trained to "
                          f"{shown} frames (each distinct-input lever on and off)")
              for env_id in TRAINED_ENVS]
    batch = Measurement(TRAINED_BATCH, "igx_trained_batch",
                        {"algo": "ppo", "env_ids": list(TRAINED_ENVS), "seeds": seeds, "frames_points": points,
                         "seconds": options.seconds, "repeats": options.repeats, "states_dir": STATES_DIR},
                        f"PPO, igx, the {len(TRAINED_ENVS)} trained groups as one batch of "
                        f"{seeds * len(TRAINED_ENVS)} runs, at {shown} frames")
    return [*groups, batch]


def child_environment(isa: str = "native") -> dict[str, str]:
    """The parent's environment, one thread for every math library, the instruction set capped as
    `isa` says (igx.cpu.ISA_CAPS), igx importable."""
    import igx

    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", **ISA_CAPS[isa])
    root = str(Path(igx.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])])
    return env


class ChildFailed(RuntimeError):
    """A measuring child exited with an error (a bug, reported with the child's stderr)."""


def run_child(measurement: Measurement, core: int, timeout: float = 900.0, isa: str = "native") -> dict:
    task = json.dumps({"kind": measurement.kind, "params": measurement.params, "core": core})
    done = subprocess.run([sys.executable, "-m", "igx.bench.child", task], env=child_environment(isa),
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0 or not done.stdout.strip():
        raise ChildFailed(f"{measurement.label} failed (exit {done.returncode}):\n{done.stderr[-4000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def run_all(options: BenchOptions, progress: Callable[[str], None] = lambda _: None) -> dict[str, dict]:
    """Every planned measurement's result, by label, measured one after another."""
    results = {}
    measurements = plan(options)
    with tempfile.TemporaryDirectory(prefix="igx-bench-") as states_dir:
        for index, measurement in enumerate(measurements, start=1):
            progress(f"[{index}/{len(measurements)}] {measurement.title}")
            if measurement.params.get("states_dir") == STATES_DIR:
                measurement = replace(measurement, params={**measurement.params, "states_dir": states_dir})
            # a trained group first trains one run to 2^20 frames: minutes, more on a slow core
            timeout = 3600.0 if measurement.kind == "igx_trained_group" else 900.0
            if measurement.side_by_side:
                cores = list(measurement.side_by_side)
                results[measurement.label] = {"cores": cores, "workers": run_children_together(
                    measurement, cores, timeout=timeout, isa=options.isa)}
            else:
                results[measurement.label] = run_child(measurement, options.core, timeout=timeout, isa=options.isa)
    return results


def options_json(options: BenchOptions) -> dict:
    return {**asdict(options), "env_seconds": options.env_seconds}


VIZDOOM_ENV = "monster_room_1"


# The ViZDoom levers' A/Bs: ELF with one lever undone, against "vizdoom/elf" (all of them on).
# label -> (what is undone, measurement params); bf16 is measured where the CPU has bf16 units.
VIZDOOM_LEVERS = {
    "batched_encoder": ("the encoder step by step in the updates", {"switched_off": ["batched_encoder"]}),
    "sequence_lstm": ("the LSTMCell step by step in the updates", {"switched_off": ["sequence_lstm"]}),
    "packed_recurrence": ("the LSTM's recurrent product unpacked (MKL's, a step)",
                          {"switched_off": ["packed_recurrence"]}),
    "shared_trunk_features": ("each ELF network its own trunk pass (minibatches and acting)",
                              {"switched_off": ["shared_trunk_features"]}),
}


def vizdoom_plan(options: BenchOptions) -> list[Measurement]:
    """ViZDoom's figures: env steps/s per core, ELF training frames/s with every lever on, with
    each lever undone in turn (and in bf16 where the CPU has bf16 units), and with two workers.
    One ELF update is 4,096 frames of recurrent training, several seconds to a minute on a CPU
    core, so a window is one update and there is no warm-up update."""
    window = {"seconds": 0.0 if options.quick else options.seconds, "repeats": 1, "burn_in": 0,
              "warm_up_update": False}
    elf = {"algo": "elf", "seeds": 1, "env_id": VIZDOOM_ENV, **window}
    plan = [
        Measurement("vizdoom/env_steps", "vizdoom_env_steps",
                    {"env_id": VIZDOOM_ENV, "n": 16, "seconds": options.env_seconds * 2}, "ViZDoom env steps/s, 16 engines"),
        Measurement("vizdoom/elf", "vizdoom_training", elf, "ELF on monster_room_1, one worker"),
    ]
    plan += [Measurement(f"vizdoom/elf_without_{lever}", "vizdoom_training", {**elf, **params},
                         f"ELF on monster_room_1, one worker, {undone} (A/B)")
             for lever, (undone, params) in VIZDOOM_LEVERS.items()]
    if options.bf16:
        plan.append(Measurement("vizdoom/elf_bf16", "vizdoom_training", {**elf, "precision": "bf16"},
                                "ELF on monster_room_1, one worker, bf16"))
    precisions = ["fp32", "bf16"] if options.bf16 else ["fp32"]
    plan.append(Measurement("vizdoom/arithmetic", "arithmetic",
                            {"algo": "elf", "seeds": 1, "env_id": VIZDOOM_ENV, "precisions": precisions},
                            "ELF on monster_room_1: one update's FLOPs (counted) and this core's product peak"))
    return plan


def run_children_together(measurement: Measurement, cores: list[int], timeout: float = 1800.0,
                          isa: str = "native") -> list[dict]:
    """The same measurement in one child per core, all at once (workers side by side)."""
    task = lambda core: json.dumps({"kind": measurement.kind, "params": measurement.params, "core": core})
    children = [subprocess.Popen([sys.executable, "-m", "igx.bench.child", task(core)], env=child_environment(isa),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for core in cores]
    results = []
    for child in children:
        out, err = child.communicate(timeout=timeout)
        if child.returncode != 0 or not out.strip():
            raise ChildFailed(f"{measurement.label} failed (exit {child.returncode}):\n{err[-4000:]}")
        results.append(json.loads(out.strip().splitlines()[-1]))
    return results


def run_vizdoom(options: BenchOptions, progress: Callable[[str], None] = lambda _: None) -> dict[str, dict]:
    """ViZDoom's measurements: one worker pinned to the bench core, then one per usable core at once."""
    plan = vizdoom_plan(options)
    cores, total = usable_cores()[:2], len(plan) + 1
    results = {}
    for index, measurement in enumerate(plan, start=1):
        progress(f"[{index}/{total}] {measurement.title}")
        results[measurement.label] = run_child(measurement, options.core, timeout=1800.0, isa=options.isa)
    progress(f"[{total}/{total}] ELF on monster_room_1, {len(cores)} workers side by side (cores {cores})")
    one = next(m for m in plan if m.label == "vizdoom/elf")
    results["vizdoom/elf_workers"] = {"cores": cores, "workers": run_children_together(one, cores, isa=options.isa)}
    return results
