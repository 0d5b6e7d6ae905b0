"""`igx bench`: it runs and reports every figure; nothing here asserts a speed (the machine decides).

The benchmark's SB3 policy must be igx's network, or the comparison means nothing: with igx's
weights copied in, it gives igx's outputs on the same observations.
"""

import math

import numpy as np
import pytest
import torch

from clitools import igx, igx_json

TOP_LEVEL_KEYS = ("ppo", "ppo_grouped_10", "elf", "env_steps", "time_shares", "peak_rss_mb", "evaluation",
                  "algorithms_fps", "projection_hours", "projection", "precision", "versions", "threads",
                  "trained_policies", "trained_batch", "slice_projection", "batch_slice_projection", "worker_costs",
                  "side_by_side")
FIGURES = {
    "ppo": ("igx_fps", "sb3_fps", "ratio_vs_sb3", "igx_fps_cpu_time", "sb3_fps_cpu_time", "ratio_vs_sb3_cpu_time"),
    "ppo_grouped_10": ("igx_fps", "igx_fps_per_seed", "sb3_fps", "ratio_vs_sb3", "ratio_vs_igx_one_run"),
    "elf": ("igx_fps", "sb3_ppo_fps", "ratio_vs_sb3_ppo"),
    "evaluation": ("untrained_policy_s", "time_limit_bound_s"),
    "projection_hours": ("without_eval", "with_eval_untrained_policy", "with_eval_time_limit_bound",
                         "batch_seeds_20_without_eval", "best_without_eval", "best_with_eval_untrained_policy",
                         "best_with_eval_time_limit_bound"),  # a worker's default batch: 20 runs
    "trained_batch": ("run_average_fps", "run_average_over_the_maps_groups", "runs"),
    "batch_slice_projection": ("training_s", "evaluation_s", "projected_wall_s"),
}
BF16_FIGURES = {
    "ppo_bf16": ("igx_fps", "sb3_fps", "ratio_vs_sb3", "ratio_vs_igx_fp32"),
    "ppo_grouped_10_bf16": ("igx_fps", "igx_fps_per_seed", "ratio_vs_sb3", "ratio_vs_igx_grouped_fp32"),
}


def positive_finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def bench():
    return igx_json("bench", "--quick", "--json", "--repeats", "1", "--seconds", "0.2")


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_every_comparison_is_reported(bench):
    assert all(key in bench for key in TOP_LEVEL_KEYS)
    for section, keys in FIGURES.items():
        for key in keys:
            assert positive_finite(bench[section][key]), (section, key, bench[section][key])


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_env_steps_and_memory_are_positive(bench):
    assert set(bench["env_steps"]) == {"16", "256"}
    for row in bench["env_steps"].values():
        assert all(positive_finite(row[k]) for k in ("igx_vec_steps_per_s", "sync_vector_env_steps_per_s", "speedup"))
    assert len(bench["peak_rss_mb"]) >= 9 and all(positive_finite(mb) for mb in bench["peak_rss_mb"].values())


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_time_shares_cover_the_wall_time(bench):
    for name in ("ppo_igx", "ppo_igx_grouped_10", "ppo_sb3", "elf_igx"):
        shares = bench["time_shares"][name]["shares"]
        assert {"optimise", "env_step", "acting", "other"} <= set(shares)
        assert all(math.isfinite(s) and s >= 0 for s in shares.values())
        assert sum(shares.values()) == pytest.approx(1.0, abs=0.02)
        assert positive_finite(shares["optimise"]) and positive_finite(shares["env_step"])


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_every_figure2_algorithm_has_a_speed(bench):
    speeds = bench["algorithms_fps"]
    assert len(speeds) == 9 and all(positive_finite(s["fps"]) and s["source"] for s in speeds.values())
    assert bench["projection"]["runs"] == 720


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_versions_threads_and_precision_are_stated(bench):
    from igx.cpu import bf16_units

    assert bench["threads"]["torch_threads_per_measurement"] == [1]
    assert bench["versions"]["stable-baselines3"][0].isdigit()
    precision = bench["precision"]
    assert precision["bf16_units"] == bf16_units()
    if bf16_units():  # the default (auto) measures bf16 beside fp32 on such a CPU
        assert precision["measured"] == ["fp32", "bf16"]
        for section, keys in BF16_FIGURES.items():
            assert all(positive_finite(bench[section][key]) for key in keys), section
        assert bench["projection_hours"]["best_mode"] in (
            "fp32, one run a worker", "fp32, --batch-seeds 10", "bf16, one run a worker", "bf16, --batch-seeds 10")
    else:
        assert precision["measured"] == ["fp32"] and "unavailable" in precision["bf16"]
        assert not set(BF16_FIGURES) & set(bench)


def test_bf16_is_refused_where_the_cpu_has_no_bf16_units(monkeypatch):
    from igx import cpu

    monkeypatch.setattr(cpu, "bf16_units", lambda: [])
    result = igx("bench", "--precision", "bf16")
    assert result.exit_code == 2
    assert "--precision bf16 is unavailable: this CPU has no bf16 matrix units" in result.output


def test_bf16_and_an_unknown_instruction_set_are_refused_under_isa():
    capped = igx("bench", "--isa", "avx2", "--precision", "bf16")
    assert capped.exit_code == 2
    assert "--precision bf16 is unavailable with --isa avx2: AVX2 has no bf16 matrix instructions" in capped.output
    unknown = igx("bench", "--isa", "sse2")
    assert unknown.exit_code == 2 and "native" in unknown.output and "avx2" in unknown.output
    assert "Traceback" not in capped.output + unknown.output


def test_a_child_under_isa_avx2_runs_avx2_kernels():
    """The cap reaches the measuring process: ATen dispatches AVX2 kernels there. The control: an
    uncapped child runs this CPU's own (the same as this process's, AVX2 or above)."""
    from igx.bench.runner import Measurement, child_environment, run_child

    steps = Measurement("env_steps", "env_steps", {"ns": [4], "seconds": 0.05, "repeats": 1}, "env steps")
    capped = run_child(steps, core=None, isa="avx2")["process"]["cpu_capability"]
    native = run_child(steps, core=None)["process"]["cpu_capability"]
    assert capped == "AVX2"
    assert native == torch.backends.cpu.get_cpu_capability()
    environment = child_environment("avx2")
    assert (environment["MKL_ENABLE_INSTRUCTIONS"], environment["ONEDNN_MAX_CPU_ISA"]) == ("AVX2", "AVX2")


def test_projection_adds_up_runs_over_jobs():
    from igx.agents.spec import figure2_ids
    from igx.bench.projection import algorithm_speeds, grid_hours

    one_hour = 2**20 / 3600.0  # frames/s at which a 2^20-frame run trains in one hour
    speeds = algorithm_speeds({"ppo": one_hour, "elf": one_hour / 2}, figure2_ids())
    assert speeds["elf"]["fps"] == one_hour / 2 and speeds["advisor"]["source"].startswith("PPO")
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.0, "time_limit_bound_s": 0.0}
    hours = grid_hours(speeds, evaluation, jobs=2, grouped_factor=1.0, best=("bf16, --batch-seeds 10", 4.0))
    assert hours["without_eval"] == pytest.approx((8 * 8 * 10 * 1 + 8 * 10 * 2) / 2)
    assert hours["best_without_eval"] == pytest.approx(hours["without_eval"] / 4)
    assert hours["with_eval_time_limit_bound"] == pytest.approx(hours["without_eval"])
    evaluation["untrained_policy_s"] = 3600.0 / 129  # 129 evaluations per run (frame 0, every 8192): one more hour each
    assert grid_hours(speeds, evaluation, 2, 1.0)["with_eval_untrained_policy"] == pytest.approx(
        hours["without_eval"] + 720 / 2)


def test_the_projection_books_the_workers_checkpoints_records_starts_and_flushes():
    """What the grid's workers spend besides training and evaluating, added up by hand: the same
    costs the `igx run` slice books (test_the_slice_books_the_workers_start_and_registry_writes)."""
    from igx.agents.spec import figure2_ids
    from igx.bench.projection import algorithm_speeds, grid_hours

    one_hour = 2**20 / 3600.0
    speeds = algorithm_speeds({"ppo": one_hour, "elf": one_hour}, figure2_ids())  # every run one hour
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.0, "time_limit_bound_s": 0.0}
    worker = {"checkpoint_s": 0.5, "checkpoint_record_s": 0.1, "update_record_s": 0.001, "evaluation_write_s": 0.2,
              "worker_start_s": 3.0, "group_build_s": 1.0, "flush_write_s": 0.01}
    hours = grid_hours(speeds, evaluation, jobs=2, grouped_factor=1.0, worker=worker)
    plain = grid_hours(speeds, evaluation, jobs=2, grouped_factor=1.0)
    assert plain["batch_seeds_10_without_eval"] == pytest.approx(720 / 2)
    # 8 maps x 10 seeds; 8 algorithms of 512 updates (52 checkpoints), ELF of 256 (26: 4,096 frames an update)
    runs = 80 * (8 * (52 * 0.6 + 512 * 0.001) + 26 * 0.6 + 256 * 0.001)
    grouped = (720 * 3600 + runs + 72 * 4.0) / (1 - 10 * 0.01 / 2)  # a start a group; ten runs flushing
    assert hours["batch_seeds_10_without_eval"] == pytest.approx(grouped / 2 / 3600)
    alone = (720 * 3600 + runs + 720 * 4.0) / (1 - 0.01 / 2)  # a start a run; one run flushing
    assert hours["without_eval"] == pytest.approx(alone / 2 / 3600)
    # with evaluations: 129 records a run more
    evaluated = (720 * 3600 + runs + 720 * 129 * 0.2 + 72 * 4.0) / (1 - 10 * 0.01 / 2)
    assert hours["batch_seeds_10_with_eval_time_limit_bound"] == pytest.approx(evaluated / 2 / 3600)
    assert hours["best_without_eval"] == pytest.approx(hours["batch_seeds_10_without_eval"])


def test_a_run_checkpoints_every_ten_updates_and_at_its_end():
    from igx.bench.projection import checkpoints_per_run, figure2_config

    config = figure2_config("ppo")  # 2^20 frames in updates of 2,048: 512 updates
    assert checkpoints_per_run(config) == 52  # updates 10, 20, ..., 510 and 512
    assert checkpoints_per_run({**config, "frames": 20480}) == 1  # the 10th update is the last


def test_the_bf16_group_over_a_run_keeps_its_measured_ratio_to_the_fp32_group():
    """Trained policies are measured in fp32 only: the projection's bf16 group is the fp32 group's
    run average times bf16's measured ratio to fp32 on the same fresh policies, not the fresh
    bf16 speed (which would book bf16 the fresh policies' few distinct inputs)."""
    from igx.bench.summary import projection_summary

    measured = lambda value: {"fps": {"median": value}}  # noqa: E731
    results = {"ppo/igx": measured(1000.0), "elf/igx": measured(500.0), "ppo/igx_grouped": measured(4000.0),
               "ppo/igx_bf16": measured(1100.0), "ppo/igx_grouped_bf16": measured(5000.0)}
    trained = {"late_explore": {"run_average_fps": {"distinct_inputs": 3000.0}},
               "open": {"run_average_fps": {"distinct_inputs": 2000.0}}}
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.0, "time_limit_bound_s": 0.0}
    hours = projection_summary(results, evaluation, 2, trained)["projection_hours"]
    assert hours["best_mode"] == "bf16, --batch-seeds 10"
    # fp32 group: 2500 / 1000 = 2.5x one run; bf16 group: 2.5 x (5000 / 4000) = 3.125x
    assert hours["batch_seeds_10_without_eval"] == pytest.approx(hours["without_eval"] / 2.5)
    assert hours["best_without_eval"] == pytest.approx(hours["without_eval"] / 3.125)


def test_alternating_windows_time_each_step_in_turn_and_give_their_ratios():
    from igx.bench.timing import alternating_windows

    calls = []

    def step(name, frames):
        def run():
            calls.append(name)
            return frames
        return run

    found = alternating_windows({"reference": step("reference", 10), "other": step("other", 30)}, 0.0, 3)
    assert calls == ["reference", "other"] * 3  # a window of 0 s is one step: one of each a round, in turn
    assert [len(found[name]["samples"]) for name in found] == [3, 3]
    for mine, theirs, ratio in zip(found["other"]["samples"], found["reference"]["samples"], found["other"]["ratio_samples"]):
        assert ratio == pytest.approx(mine / theirs)
    assert found["reference"]["ratio_samples"] == [1.0, 1.0, 1.0]


def test_an_algorithm_measured_against_ppo_stands_at_ppos_speed_times_its_ratio():
    """The 10-seed projection divides every algorithm's one-run speed by PPO's (its 10-seed factor):
    with the algorithms measured as ratios to PPO in alternating windows, PPO's one-run window
    drops out, so a spell that window met does not move the 10-seed hours (it did: a fast PPO
    window made every other algorithm look slow against it)."""
    from igx.bench.summary import measured_algorithm_speeds, projection_summary

    measured = lambda value: {"fps": {"median": value}}  # noqa: E731
    results = {"ppo/igx": measured(1000.0), "elf/igx": measured(500.0), "ppo/igx_grouped": measured(4000.0),
               "algo/elf": {**measured(900.0), "ratio_to_against": 0.6},
               "algo/advisor": {**measured(700.0), "ratio_to_against": 0.8},
               "algo/teacher_distill": measured(2000.0)}  # timed alone: taken as it is
    speeds = measured_algorithm_speeds(results)
    assert speeds == {"ppo": 1000.0, "elf": 600.0, "advisor": 800.0, "teacher_distill": 2000.0}
    trained = {"late_explore": {"run_average_fps": {"distinct_inputs": 3000.0}}}
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.0, "time_limit_bound_s": 0.0}
    summary = projection_summary(results, evaluation, 2, trained)
    assert summary["algorithms_fps"]["advisor"]["source"].startswith("measured: its speed over PPO's")
    assert summary["algorithms_fps"]["teacher_distill"]["source"] == "measured"

    def grouped_hours(ppo_window: float) -> float:
        return projection_summary({**results, "ppo/igx": measured(ppo_window)}, evaluation, 2,
                                  trained)["projection_hours"]["batch_seeds_10_without_eval"]

    # Teacher Distill timed alone: PPO's window in a faster spell moves the 10-seed hours
    assert grouped_hours(2000.0) > grouped_hours(1000.0) * 1.05
    results["algo/teacher_distill"]["ratio_to_against"] = 2.0  # every algorithm against PPO: it does not
    assert grouped_hours(2000.0) == pytest.approx(grouped_hours(1000.0))


def test_the_batched_figures_take_the_trained_batch_a_grid_worker_trains():
    """With the trained groups' batch measured, the batched figures are a worker's default batch
    (20 runs) at the batch's run-average speed, its runs' bookkeeping booked per batch of 20; the
    batch's summary reads its points against the maps' own groups."""
    from igx.bench.summary import projection_summary, trained_batch_summary

    windows = lambda value: {"median": value}  # noqa: E731
    results = {f"trained/{env}": {"points": [{"frames": 0, "distinct_inputs": windows(fps)},
                                             {"frames": 2**20, "distinct_inputs": windows(fps)}]}
               for env, fps in (("late_explore", 3000.0), ("open", 2000.0))}
    results["trained_batch"] = {"env_ids": ["late_explore", "open"], "runs": 20, "seeds_per_map": 10,
                                "points": [{"frames": 0, "distinct_inputs": windows(3000.0)},
                                           {"frames": 2**20, "distinct_inputs": windows(3000.0)}]}
    batch = trained_batch_summary(results)
    assert batch["run_average_fps"] == pytest.approx(3000.0)
    assert [p["over_the_maps_groups"] for p in batch["points"]] == pytest.approx([1.2, 1.2])
    assert batch["run_average_over_the_maps_groups"] == pytest.approx(1.2)
    assert trained_batch_summary({}) is None

    measured = lambda value: {"fps": {"median": value}}  # noqa: E731
    runs = {"ppo/igx": measured(1000.0), "elf/igx": measured(500.0), "ppo/igx_grouped": measured(4000.0)}
    trained = {"late_explore": {"run_average_fps": {"distinct_inputs": 2500.0}}}
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.0, "time_limit_bound_s": 0.0}
    groups = projection_summary(runs, evaluation, 2, trained)
    batched = projection_summary(runs, evaluation, 2, trained, batch)
    assert batched["projection"]["batch"] == 20 and groups["projection"]["batch"] == 10
    assert batched["projection_hours"]["best_mode"] == "fp32, --batch-seeds 20"
    assert batched["projection_hours"]["batch_seeds_20_without_eval"] == pytest.approx(
        groups["projection_hours"]["batch_seeds_10_without_eval"] * 2500.0 / 3000.0)
    assert any("one batch of 20 runs" in line for line in batched["projection"]["assumptions"])


def igx_outputs(network, obs: dict[str, np.ndarray]):
    from igx.agents.rollout import to_tensors

    logits, values = network(to_tensors(obs))
    return torch.log_softmax(logits, dim=-1), values


def sb3_outputs(policy, obs: dict[str, np.ndarray]):
    tensors, _ = policy.obs_to_tensor({k: obs[k] for k in ("image", "observed_color")})
    distribution = policy.get_distribution(tensors)
    return distribution.distribution.logits, policy.predict_values(tensors).squeeze(-1)


def copy_igx_weights(policy, network) -> None:
    """igx's parameters into SB3's layers, module by module (the two layouts differ only in names)."""
    pairs = [
        (policy.features_extractor.object_embedding, network.object_embedding),
        (policy.features_extractor.color_embedding, network.color_embedding),
        (policy.features_extractor.memory_embedding, network.memory_embedding),
        (policy.features_extractor.trunk, network.trunk),
        (policy.mlp_extractor.policy_net[0], network.policy_head[0]),
        (policy.action_net, network.policy_head[2]),
        (policy.mlp_extractor.value_net[0], network.value_head[0]),
        (policy.value_net, network.value_head[2]),
    ]
    for theirs, ours in pairs:
        theirs.load_state_dict(ours.state_dict())


@torch.no_grad()
def test_sb3_policy_is_igx_network():
    from environments.minigrid.vector import MinigridVecEnv
    from igx.agents.nets import MinigridActorCritic
    from igx.bench.sb3_baseline import build_model

    model = build_model()
    network = MinigridActorCritic(num_actions=7, hidden_size=256)
    copy_igx_weights(model.policy, network)
    env = MinigridVecEnv("late_explore", list(range(32)))
    obs, rng = env.reset(), np.random.default_rng(0)
    for _ in range(20):  # past the first ball sightings, so observed_color varies
        obs = env.step(rng.integers(0, 3, size=32))[0]
    assert len(set(obs["observed_color"].tolist())) > 1
    ours, theirs = igx_outputs(network, obs), sb3_outputs(model.policy, obs)
    torch.testing.assert_close(theirs[0], ours[0])
    torch.testing.assert_close(theirs[1], ours[1])


@pytest.mark.slow
def test_vizdoom_bench_reports_env_and_elf_figures():
    """`igx bench --vizdoom --quick`: ViZDoom's env steps/s per core and ELF's frames/s, one worker
    and one per core side by side (about three minutes: an ELF update is 4,096 recurrent frames)."""
    doom = igx_json("bench", "--vizdoom", "--quick", "--json")["vizdoom"]
    assert doom["env_id"] == "monster_room_1" and doom["elf_frames_per_update"] == 4096
    assert positive_finite(doom["env_steps_per_s_per_core"]) and positive_finite(doom["elf_one_worker_fps"])
    assert set(doom["levers"]) == {"batched_encoder", "sequence_lstm", "packed_recurrence",
                                   "shared_trunk_features"}
    for lever in doom["levers"].values():
        assert positive_finite(lever["fps_without"])
        assert lever["speedup"] == pytest.approx(doom["elf_one_worker_fps"] / lever["fps_without"])
    from igx.cpu import bf16_units

    assert ("elf_one_worker_fps_bf16" in doom) == bool(bf16_units())  # --precision auto
    assert len(doom["elf_workers_fps_each"]) == doom["elf_workers"] >= 1
    assert all(positive_finite(f) for f in doom["elf_workers_fps_each"])
    assert doom["elf_workers_fps_total"] == pytest.approx(sum(doom["elf_workers_fps_each"]))
    arithmetic = doom["arithmetic"]
    assert positive_finite(arithmetic["mflop_per_frame"]) and {"convolution", "convolution_backward"} <= set(
        arithmetic["gflop_per_update_by_op"])
    fp32 = arithmetic["fp32"]
    assert fp32["measured_fps"] == doom["elf_one_worker_fps"]
    assert fp32["ceiling_fps_with_env"] < min(fp32["ceiling_fps_learning"], doom["env_steps_per_s_per_core"])


def test_the_vizdoom_summary_puts_the_counted_arithmetic_beside_the_measured_speed():
    from igx.bench.report import vizdoom_arithmetic_lines
    from igx.bench.summary import vizdoom_arithmetic

    results = {"vizdoom/env_steps": {"steps_per_s_per_core": 600.0},
               "vizdoom/elf": {"fps": {"median": 100.0}},
               "vizdoom/arithmetic": {"mflop_per_frame": 250.0, "by_op": {"convolution": 4 * 10**11, "mm": 10**11},
                                      "gemm_peak_gflops": {"fp32": 75.0}}}
    arithmetic = vizdoom_arithmetic(results)["arithmetic"]
    # 75 GFLOP/s over 250 MFLOP a frame: 300 frames/s learning alone; with 600 engine steps/s: 200
    assert arithmetic["fp32"]["ceiling_fps_learning"] == pytest.approx(300.0)
    assert arithmetic["fp32"]["ceiling_fps_with_env"] == pytest.approx(200.0)
    assert arithmetic["fp32"]["achieved_gflops"] == pytest.approx(25.0)
    assert arithmetic["gflop_per_update_by_op"] == {"convolution": 400.0, "mm": 100.0}
    assert "bf16" not in arithmetic  # no bf16 measured: no bf16 ceiling
    lines = vizdoom_arithmetic_lines(arithmetic)
    assert "250.0 MFLOP a frame" in lines[0] and "convolution 400, mm 100" in lines[0]
    assert "at most 300.0 frames/s learning alone, 200.0 with the engines" in lines[1]
    assert vizdoom_arithmetic({k: v for k, v in results.items() if k != "vizdoom/arithmetic"}) == {}


def test_a_runs_average_speed_integrates_seconds_per_frame_between_the_points():
    from igx.bench.trained import evaluation_seconds, mean_over_run, run_average

    def point(frames, fps, evaluation):
        return {"frames": frames, "distinct_inputs": {"median": fps}, "acting_every_row": {"median": fps / 1.5},
                "every_row": {"median": fps / 2},
                "evaluation_s": [evaluation]}

    points = [point(0, 1000.0, 1.0), point(100, 500.0, 3.0)]
    # 1 ms per frame rising linearly to 2 ms: 1.5 ms on average, 666.7 frames/s (not the 750 of the fps' mean)
    assert run_average(points, 100) == pytest.approx(2000.0 / 3)
    assert run_average(points, 100, "every_row") == pytest.approx(1000.0 / 3)
    assert evaluation_seconds(points, 100) == pytest.approx(2.0)
    # past the last point the last value holds; before the first, the first
    assert mean_over_run([(0, 1.0), (50, 3.0)], 100) == pytest.approx((50 * 2.0 + 50 * 3.0) / 100)
    assert mean_over_run([(50, 4.0)], 100) == pytest.approx(4.0)


def test_the_trained_group_is_measured_at_each_point_with_and_without_each_distinct_lever():
    from igx.bench.trained import measure_trained_group

    # the last point is the trained run's end (its budget), as 2^20 is in the full bench: the group
    # adopting a finished run must still train
    result = measure_trained_group("ppo", "late_explore", seeds=2, frames_points=[4096], seconds=0.05, repeats=1,
                                   budget=4096)
    assert [p["frames"] for p in result["points"]] == [0, 4096]
    for p in result["points"]:
        assert all(positive_finite(p[mode]["median"]) for mode in ("distinct_inputs", "acting_every_row", "every_row"))
        assert 1 <= p["distinct_inputs_per_minibatch"] < p["minibatch_size"]  # a rollout repeats its views
        assert positive_finite(min(p["evaluation_s"])) and positive_finite(min(p["checkpoint_s"]))
        assert p["arithmetic"]["frames"] == 2 * 2048 and positive_finite(p["arithmetic"]["mflop_per_frame"])
    assert result["training_group_s"] > 0 and positive_finite(result["gemm_peak_gflops"])


def test_the_trained_policies_evaluation_cost_is_booked_for_every_run():
    """The grid's evaluations at the cost the bench measured on its trained policies (averaged
    over the maps it trained): 129 evaluations a run of 3600/129 s each are one more hour a run."""
    from igx.bench.summary import projection_summary

    measured = lambda value: {"fps": {"median": value}}  # noqa: E731
    results = {"ppo/igx": measured(1000.0), "elf/igx": measured(500.0), "ppo/igx_grouped": measured(4000.0)}
    cost = 3600.0 / 129
    trained = {"late_explore": {"run_average_fps": {"distinct_inputs": 3000.0}, "run_average_evaluation_s": cost / 2},
               "open": {"run_average_fps": {"distinct_inputs": 2000.0}, "run_average_evaluation_s": cost * 1.5}}
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.0, "time_limit_bound_s": 0.0}
    hours = projection_summary(results, evaluation, 2, trained)["projection_hours"]
    assert hours["with_eval_trained_policies"] == pytest.approx(hours["without_eval"] + 720 / 2)
    assert hours["best_with_eval_trained_policies"] == pytest.approx(hours["best_without_eval"] + 720 / 2)
    assert "with_eval_trained_policies" not in projection_summary(results, evaluation, 2, {})["projection_hours"]


def test_the_worker_costs_are_measured_on_a_real_worker_and_registry():
    """The costs the slice projection books, measured as the bench measures them: a real worker
    process started and stopped, a real SQLite registry written (positive where they cost)."""
    from igx.bench.worker_costs import measure_worker_costs

    worker = measure_worker_costs(seeds=2, repeats=1)
    for key in ("worker_start_s", "group_build_s", "evaluation_write_s", "flush_write_s", "update_record_s"):
        assert positive_finite(worker[key]), key
    assert worker["checkpoint_record_s"] >= 0


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_the_benchs_slice_is_the_sum_of_what_it_books(bench):
    assert set(bench["worker_costs"]) >= {"worker_start_s", "group_build_s", "checkpoint_record_s"}
    cut = bench["slice_projection"]
    assert cut["projected_wall_s"] == pytest.approx(sum(cut[k] for k in ("training_s", "evaluation_s", "checkpoint_s",
                                                                         "start_s", "registry_s")))


def test_the_slice_books_the_workers_start_and_registry_writes():
    """The slice projection added up by hand from given costs."""
    from igx.bench.summary import slice_projection

    trained = {"late_explore": {"seeds": 10, "run_average_fps": {"distinct_inputs": 2**20 * 10 / 300.0},
                                "run_average_evaluation_s": 0.02, "run_average_checkpoint_s": 0.01}}
    costs = {"worker_start_s": 1.5, "group_build_s": 0.5, "evaluation_write_s": 0.003, "flush_write_s": 0.002,
             "update_record_s": 1e-5, "checkpoint_record_s": 0.004}
    by_hand = slice_projection(trained, costs)
    # 129 evaluations and 52 checkpoints a run (512 updates), 10 runs; a flush each 2 s of the run's wall
    wall = 300.0 + 10 * 129 * 0.02 + 10 * 52 * 0.01
    registry = 10 * (129 * 0.003 + 52 * 0.004 + 512 * 1e-5) + 10 * (wall / 2.0) * 0.002
    assert by_hand["start_s"] == pytest.approx(2.0)
    assert by_hand["registry_s"] == pytest.approx(registry)
    assert by_hand["projected_wall_s"] == pytest.approx(wall + 2.0 + registry)
    assert "registry_s" not in slice_projection(trained) and "registry" in slice_projection(trained)["not_booked"]


def test_the_batch_slice_books_two_maps_runs_in_one_worker():
    """The batch slice (`igx run --env late_explore --env open --seeds 10 --jobs 1`: one worker,
    one batch of 20 runs) added up by hand: training at the batch's speed, each map's runs
    evaluated and checkpointed at their map's costs, the runs' build scaled from the measured
    group's 10 to 20, twenty runs flushing."""
    from igx.bench.summary import slice_projection

    trained = {"late_explore": {"seeds": 10, "run_average_fps": {"distinct_inputs": 1.0},
                                "run_average_evaluation_s": 0.02, "run_average_checkpoint_s": 0.01},
               "open": {"seeds": 10, "run_average_fps": {"distinct_inputs": 1.0},
                        "run_average_evaluation_s": 0.05, "run_average_checkpoint_s": 0.03}}
    batch = {"env_ids": ["late_explore", "open"], "run_average_fps": 2**20 * 20 / 600.0}
    costs = {"seeds": 10, "worker_start_s": 1.5, "group_build_s": 0.5, "evaluation_write_s": 0.003,
             "flush_write_s": 0.002, "update_record_s": 1e-5, "checkpoint_record_s": 0.004}
    cut = slice_projection(trained, costs, batch)
    assert cut["command"] == "igx run --algo ppo --env late_explore --env open --seeds 10 --jobs 1"
    assert cut["runs"] == 20 and cut["training_s"] == pytest.approx(600.0)
    assert cut["evaluation_s"] == pytest.approx(10 * 129 * (0.02 + 0.05))
    assert cut["checkpoint_s"] == pytest.approx(10 * 52 * (0.01 + 0.03))
    assert cut["start_s"] == pytest.approx(1.5 + 0.5 * 2)
    wall = 600.0 + cut["evaluation_s"] + cut["checkpoint_s"]
    registry = 20 * (129 * 0.003 + 52 * 0.004 + 512 * 1e-5) + 20 * (wall / 2.0) * 0.002
    assert cut["registry_s"] == pytest.approx(registry)
    assert cut["projected_wall_s"] == pytest.approx(wall + 2.5 + registry)
    assert slice_projection({"late_explore": trained["late_explore"]}, costs, batch) == {}  # a map not trained


@pytest.mark.slow  # one real `igx bench --quick` for all of these: over a minute
def test_the_bench_times_a_worker_per_core_side_by_side_and_the_projection_takes_their_speed(bench):
    from igx.cpu import usable_cores

    sharing = bench["side_by_side"]
    if len(usable_cores()) < 2:
        assert sharing == {"workers": 1, "factor": 1.0, "measured": False}
        return
    assert sharing["measured"] and sharing["workers"] == len(usable_cores()) == bench["projection"]["jobs"]
    assert all(positive_finite(value) for value in sharing["fps_each"])
    assert 0 < sharing["factor"] <= 1 and sharing["factor"] == min(1.0, sharing["ratio"])
    assert bench["projection"]["sharing_factor"] == sharing["factor"]


def test_workers_side_by_side_are_real_children_one_a_core():
    """Real measuring children, one pinned to each usable core at once, each timing its own group."""
    from igx.bench.runner import Measurement, run_children_together
    from igx.bench.summary import fps
    from igx.cpu import usable_cores

    cores = usable_cores()[:2]
    window = {"algo": "ppo", "seeds": 2, "precision": "fp32", "seconds": 0.05, "repeats": 1, "burn_in": 0}
    workers = run_children_together(Measurement("side", "igx_training", window, "side by side"), cores)
    assert [w["process"]["cores"] for w in workers] == [[core] for core in cores]
    assert all(fps(w) > 0 for w in workers)


def test_the_projection_takes_each_worker_at_its_speed_side_by_side():
    """Side by side each worker ran at 0.8x of one alone: the grid's hours are 1/0.8 of what the
    cores alone would give; a ratio over 1 (the host's drift) is taken as 1; one core shares nothing."""
    from igx.bench.summary import projection_summary, side_by_side_summary

    measured = lambda value: {"fps": {"median": value}, "process": {"peak_rss_mb": 400.0}}  # noqa: E731
    results = {"ppo/igx": measured(1000.0), "elf/igx": measured(500.0), "ppo/igx_grouped": measured(4000.0)}
    evaluation = {"max_steps": 162, "untrained_policy_s": 0.01, "time_limit_bound_s": 0.1}
    apart = projection_summary(results, evaluation, 2, {})
    assert side_by_side_summary(results) == {"workers": 1, "factor": 1.0, "measured": False}
    results["ppo/igx_grouped_side_by_side"] = {"cores": [0, 1], "workers": [measured(3000.0), measured(3400.0)]}
    sharing = side_by_side_summary(results)
    assert sharing["ratio"] == pytest.approx(0.8) and sharing["factor"] == pytest.approx(0.8)
    assert sharing["fps_total"] == pytest.approx(6400.0)
    shared = projection_summary(results, evaluation, 2, {})
    for key, hours in apart["projection_hours"].items():
        if key != "best_mode":
            assert shared["projection_hours"][key] == pytest.approx(hours / 0.8), key
    assert shared["projection"]["sharing_factor"] == pytest.approx(0.8)
    assert "0.800x" in " ".join(shared["projection"]["assumptions"])
    alone = projection_summary(results, evaluation, 1, {})  # one job: nothing shared, whatever was measured
    assert alone["projection"]["sharing_factor"] == 1.0
    assert alone["projection_hours"]["without_eval"] == pytest.approx(2 * apart["projection_hours"]["without_eval"])
    results["ppo/igx_grouped_side_by_side"]["workers"] = [measured(4400.0), measured(4200.0)]
    assert side_by_side_summary(results)["factor"] == 1.0 and side_by_side_summary(results)["ratio"] > 1


def test_the_plan_times_the_group_side_by_side_only_where_there_are_cores_to_share(monkeypatch):
    from igx.bench import runner

    options = runner.make_options(quick=True, repeats=None, seconds=None, burn_in=None, core=0)
    monkeypatch.setattr(runner, "usable_cores", lambda: [0, 1])
    labels = [m.label for m in runner.plan(options)]
    together = [m for m in runner.plan(options) if m.side_by_side]
    assert [m.label for m in together] == ["ppo/igx_grouped_side_by_side"]
    assert labels.index("ppo/igx_grouped_side_by_side") == labels.index("ppo/igx_grouped") + 1  # right after it
    assert together[0].params == next(m for m in runner.plan(options) if m.label == "ppo/igx_grouped").params
    monkeypatch.setattr(runner, "usable_cores", lambda: [0])
    assert not any(m.side_by_side for m in runner.plan(options))
