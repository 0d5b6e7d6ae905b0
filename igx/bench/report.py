"""`igx bench` as text: one section per comparison, every figure a median, ratios in place."""

from __future__ import annotations

SHARE_COLUMNS = ("optimise", "advantages", "env_step", "acting", "collect_other", "other")
SHARE_ROWS = (("ppo_igx", "PPO, igx"), ("ppo_igx_grouped_10", "PPO, igx, 10 seeds"), ("ppo_sb3", "PPO, SB3"),
              ("elf_igx", "ELF, igx"))


def header(summary: dict) -> list[str]:
    options, threads = summary["options"], summary["threads"]
    mode = "quick" if options["quick"] else "full"
    return [
        f"igx bench ({mode}): medians of {options['repeats']} window{'s' if options['repeats'] > 1 else ''} "
        f"of {options['seconds']:g} s per figure; "
        f"each measurement in its own process pinned to core {threads['pinned_core']}, "
        f"{threads['torch_threads_per_measurement'][0]} torch thread, one measurement at a time",
        f"training timed after a burn-in of {options['burn_in']} updates" + (
            "" if options["burn_in"] >= 32 else " (early training: faster than the steady state a long run "
                                                "sees; see --burn-in)"),
    ]


def env_section(env_steps: dict) -> list[str]:
    lines = ["", "Env steps/s, late_explore, one thread (random actions)",
             f"{'N':>7} {'igx MinigridVecEnv':>19} {'gymnasium SyncVectorEnv':>24} {'speedup':>8}"]
    for n, row in env_steps.items():
        lines.append(f"{n:>7} {row['igx_vec_steps_per_s']:>19,.0f} {row['sync_vector_env_steps_per_s']:>24,.0f} "
                     f"{row['speedup']:>7.1f}x")
    return lines


def training_section(summary: dict) -> list[str]:
    ppo, elf = summary["ppo"], summary["elf"]
    grouped = summary[next(k for k in summary if k.startswith("ppo_grouped_"))]
    grouped_title = f"PPO, igx, {grouped['seeds']} seeds together (aggregate)"
    rows = [
        ("PPO, igx, one run", ppo["igx_fps"], f"{ppo['ratio_vs_sb3']:.2f}x SB3", ppo["igx_fps_cpu_time"],
         f"{ppo['ratio_vs_sb3_cpu_time']:.2f}x"),
        (grouped_title, grouped["igx_fps"], f"{grouped['ratio_vs_sb3']:.2f}x SB3, "
         f"{grouped['ratio_vs_igx_one_run']:.2f}x one run", grouped["igx_fps_cpu_time"],
         f"{grouped['ratio_vs_sb3_cpu_time']:.2f}x, {grouped['ratio_vs_igx_one_run_cpu_time']:.2f}x"),
        ("PPO, Stable-Baselines3 (DummyVecEnv, 16 envs)", ppo["sb3_fps"], "1.00x", ppo["sb3_fps_cpu_time"], "1.00x"),
        ("ELF, igx, one run", elf["igx_fps"], f"{elf['ratio_vs_sb3_ppo']:.2f}x SB3 PPO", elf["igx_fps_cpu_time"],
         f"{elf['ratio_vs_sb3_ppo_cpu_time']:.2f}x"),
    ]
    lines = ["", "Training frames/s on late_explore, the paper's network and PPO hyperparameters (fp32 unless marked)",
             f"  {'':<46} {'frames/s':>9}  {'ratio':<26} {'per CPU-s':>9}  ratio"]
    rows += bf16_rows(summary)
    lines += [f"  {title:<46} {wall:>9,.0f}  {ratio:<26} {cpu:>9,.0f}  {cpu_ratio}"
              for title, wall, ratio, cpu, cpu_ratio in rows]
    lines += [f"  {grouped['igx_fps_per_seed']:,.0f} frames/s per seed in the group; {elf['reference']}",
              "  (per CPU-s: frames per second of the measuring process's CPU time, less disturbed by other "
              "processes on a shared machine)"]
    return lines


def bf16_rows(summary: dict) -> list[tuple]:
    one = summary.get("ppo_bf16")
    grouped = next((v for k, v in summary.items() if k.startswith("ppo_grouped_") and k.endswith("_bf16")), None)
    if one is None or grouped is None:
        return []
    return [
        ("PPO, igx, one run, bf16", one["igx_fps"], f"{one['ratio_vs_sb3']:.2f}x SB3, {one['ratio_vs_igx_fp32']:.2f}x fp32",
         one["igx_fps_cpu_time"], f"{one['ratio_vs_sb3_cpu_time']:.2f}x"),
        (f"PPO, igx, {grouped['seeds']} seeds together, bf16", grouped["igx_fps"],
         f"{grouped['ratio_vs_sb3']:.2f}x SB3, {grouped['ratio_vs_igx_grouped_fp32']:.2f}x fp32",
         grouped["igx_fps_cpu_time"], f"{grouped['ratio_vs_sb3_cpu_time']:.2f}x"),
    ]


def shares_section(shares: dict) -> list[str]:
    lines = ["", "Share of wall time per update, median window of instrumented runs (acting: network forward, "
             "sampling, log-probs while collecting; other: what no wrapped call covers)",
             f"  {'':<18}" + "".join(f"{c:>14}" for c in SHARE_COLUMNS) + f"{'ms/update':>11}"]
    for key, title in SHARE_ROWS:
        row = shares[key]
        lines.append(f"  {title:<18}" + "".join(f"{100 * row['shares'][c]:>13.1f}%" for c in SHARE_COLUMNS)
                     + f"{row['wall_ms_per_update']:>11.1f}")
    return lines


def breakdown_section(profile: dict, title: str, per_step_path: str) -> list[str]:
    """Every instrumented section: ms per update, calls per update, µs per call."""
    steps = profile["calls_per_update"].get(per_step_path, 0)
    lines = ["", f"{title} (instrumented; {steps:.0f} env steps per update)",
             f"  {'section':<38} {'ms/update':>10} {'calls':>7} {'µs/call':>9}"]
    for path, ms in profile["ms_per_update"].items():
        calls = profile["calls_per_update"][path]
        lines.append(f"  {path:<38} {ms:>10.2f} {calls:>7.0f} {1000 * ms / calls:>9.1f}")
    return lines


def memory_section(peaks: dict, walls: dict) -> list[str]:
    lines = ["", "Peak RSS per measuring process (VmHWM, MiB) and its wall time",
             f"  {'measurement':<28} {'MiB':>8} {'s':>7}"]
    lines += [f"  {label:<28} {mb:>8.0f} {walls[label]:>7.1f}" for label, mb in peaks.items()]
    return lines


def projection_section(summary: dict) -> list[str]:
    facts, hours, evaluation = summary["projection"], summary["projection_hours"], summary["evaluation"]
    lines = ["", f"Evaluation ({evaluation['episodes']} episodes, one per env): "
             f"{evaluation['untrained_policy_s']:.3f} s with the initial network (mean length "
             f"{evaluation['untrained_policy_episode_length']:.1f}), {evaluation['time_limit_bound_s']:.3f} s when "
             f"every episode runs to the {evaluation['max_steps']}-step limit",
             "", f"Figure-2 grid: {facts['maps']} maps x {facts['algorithms']} algorithms x {facts['seeds']} seeds "
             f"x {facts['frames_per_run']:,} frames = {facts['runs']} runs, --jobs {facts['jobs']}"]
    for algo, speed in summary["algorithms_fps"].items():
        lines.append(f"  {algo:<22} {speed['fps']:>9,.0f} frames/s  ({speed['source']})")
    lines += side_by_side_lines(summary.get("side_by_side"))
    lines += [
        f"  without evaluation                               {hours['without_eval']:>8.1f} h",
        f"  with evaluation every {facts['eval_every']} frames ({facts['eval_episodes']} episodes): "
        f"{hours['with_eval_untrained_policy']:.1f} h (initial-network cost) to "
        f"{hours['with_eval_time_limit_bound']:.1f} h (time-limit bound)",
    ]
    seeds = facts.get("batch", facts["seeds"])
    lines.append(f"  with --batch-seeds {seeds}: {hours[f'batch_seeds_{seeds}_without_eval']:.1f} h without evaluation, "
                 f"{hours[f'batch_seeds_{seeds}_with_eval_time_limit_bound']:.1f} h with it (time-limit bound)")
    lines.append(f"  best mode measured ({hours['best_mode']}): {hours['best_without_eval']:.1f} h without evaluation, "
                 f"{hours['best_with_eval_untrained_policy']:.1f} h to {hours['best_with_eval_time_limit_bound']:.1f} h "
                 "with it")
    if "best_with_eval_trained_policies" in hours:
        lines.append(f"  with evaluation at its cost measured on trained policies: {hours['with_eval_trained_policies']:.1f} h; "
                     f"--batch-seeds {seeds} {hours[f'batch_seeds_{seeds}_with_eval_trained_policies']:.1f} h; "
                     f"best mode {hours['best_with_eval_trained_policies']:.1f} h")
    lines += [f"  assumes {a}" for a in facts["assumptions"]]
    return lines


def side_by_side_lines(sharing: dict | None) -> list[str]:
    if not sharing or not sharing.get("measured"):
        return []
    each = ", ".join(f"{value:,.0f}" for value in sharing["fps_each"])
    return [f"  {sharing['workers']} 10-seed workers side by side (cores {sharing['cores']}): {each} frames/s each "
            f"({sharing['fps_total']:,.0f} in all; peak RSS "
            f"{', '.join(f'{mb:.0f}' for mb in sharing['peak_rss_mb'])} MiB) against {sharing['alone_fps']:,.0f} alone "
            f"just before: {sharing['ratio']:.3f}x a worker, the grid's workers taken at {sharing['factor']:.3f}x"]


def trained_section(summary: dict) -> list[str]:
    """The group's speed on trained policies' rollouts, the distinct-input pass's A/B, the slice."""
    trained = summary.get("trained_policies") or {}
    if not trained:
        return []
    lines = ["", "PPO group on rollouts of policies trained this far (the group itself trained in this invocation, each seed its own run)",
             "  (both: minibatches and acting once per distinct input; no table: acting on every row; "
             "neither: every row everywhere; kFLOP/fr: an update's counted arithmetic a frame with both, "
             "of peak: the share of this core's product peak the both speed does it at)",
             f"  {'map':<14} {'frames':>9} {'distinct/mb':>11} {'both fps':>9} {'no table':>9} {'neither':>9} "
             f"{'table':>6} {'both':>6} {'eval s':>7} {'kFLOP/fr':>8} {'of peak':>7}"]
    for env_id, entry in trained.items():
        for p in entry["points"]:
            counted = p.get("arithmetic")
            arithmetic = (f" {1000 * counted['mflop_per_frame']:>8,.0f} {100 * counted['share_of_peak']:>6.1f}%"
                          if counted else "")
            lines.append(f"  {env_id:<14} {p['frames']:>9,} {p['distinct_inputs_per_minibatch']:>7.1f}/{p['minibatch_size']:<3} "
                         f"{p['distinct_inputs_fps']:>9,.0f} {p['acting_every_row_fps']:>9,.0f} {p['every_row_fps']:>9,.0f} "
                         f"{p['acting_table_speedup']:>5.2f}x {p['distinct_inputs_speedup']:>5.2f}x {p['evaluation_s']:>7.2f}"
                         f"{arithmetic}")
        average = entry["run_average_fps"]
        lines.append(f"  {env_id:<14} over a run: {average['distinct_inputs']:,.0f} frames/s "
                     f"({average['acting_every_row']:,.0f} without the acting table, {average['every_row']:,.0f} "
                     f"with neither), {entry['seeds']} seeds")
    batch = summary.get("trained_batch")
    if batch:
        at = ", ".join(f"{p['frames']:,}: {p['fps']:,.0f} ({p['over_the_maps_groups']:.2f}x)" for p in batch["points"])
        lines.append(f"  {' + '.join(batch['env_ids'])} as one batch of {batch['runs']} runs (a grid worker's): {at}; "
                     f"over a run {batch['run_average_fps']:,.0f} frames/s, "
                     f"{batch['run_average_over_the_maps_groups']:.2f}x the maps' own groups")
    for cut in (summary.get("slice_projection") or {}, summary.get("batch_slice_projection") or {}):
        if not cut:
            continue
        extra = (f" + {cut['start_s']:.1f} s the worker's start + {cut['registry_s']:.1f} s registry writes"
                 if "registry_s" in cut else "")
        lines.append(f"  projected `{cut['command']}`: {cut['projected_wall_s'] / 60:.1f} min "
                     f"({cut['training_s'] / 60:.1f} training + {cut['evaluation_s'] / 60:.1f} evaluation + "
                     f"{cut['checkpoint_s'] / 60:.1f} checkpoints{extra}, one worker; not booked: {cut['not_booked']})")
    worker = summary.get("worker_costs") or {}
    if worker:
        lines.append(f"  a worker's costs (igx.bench.worker_costs): start {worker['worker_start_s']:.2f} s, "
                     f"{worker['seeds']} runs built {worker['group_build_s']:.2f} s; registry writes: an evaluation "
                     f"{1000 * worker['evaluation_write_s']:.1f} ms, a flush {1000 * worker['flush_write_s']:.1f} ms, "
                     f"a checkpoint's record {1000 * worker['checkpoint_record_s']:.1f} ms, an update's record "
                     f"{1e6 * worker['update_record_s']:.0f} µs")
    return lines


def footer(summary: dict) -> list[str]:
    versions, threads = summary["versions"], summary["threads"]
    return [
        "", f"Precision: {', '.join(summary['precision']['measured'])} measured; {summary['precision']['bf16']}.",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items() if k not in ("platform", "cpu")),
        f"Machine: {versions['cpu']}, {threads['usable_cores']} usable cores; {versions['platform']}",
        f"Threads: torch {threads['torch_threads_per_measurement']}, interop "
        f"{threads['torch_interop_threads_per_measurement']}, OMP_NUM_THREADS={threads['OMP_NUM_THREADS']}, "
        f"MKL_NUM_THREADS={threads['MKL_NUM_THREADS']}, pinned to core {threads['pinned_core']}",
        instruction_set(threads),
        "Process settings as igx's workers: denormals flushed in "
        f"{listed(threads['flush_denormal'])}; glibc keeps freed memory in {listed(threads['allocator_keeps_freed_memory'])}",
    ]


def instruction_set(threads: dict) -> str:
    """Which kernels the measurements ran, and what capped them (`igx bench --isa`)."""
    ran = "/".join(threads["cpu_capability_per_measurement"])
    if threads["isa"] == "native":
        return f"Instruction set: this CPU's own (torch kernels {ran})"
    capped = ", ".join(f"{name}={value}" for name, value in threads["isa_environment"].items())
    return f"Instruction set: capped at {threads['isa'].upper()} by --isa {threads['isa']} ({capped}; torch kernels {ran})"


def listed(flags: dict[str, bool]) -> str:
    on = [label for label, value in flags.items() if value]
    return ", ".join(on) if on else "none"


def render(summary: dict) -> str:
    shares = summary["time_shares"]
    lines = [*header(summary), *env_section(summary["env_steps"]), *training_section(summary),
             *shares_section(shares),
             *breakdown_section(shares["ppo_igx"], "Inside one igx PPO update", "update/collect/env_step"),
             *breakdown_section(shares["ppo_sb3"], "Inside one SB3 PPO iteration", "collect/env_step"),
             *memory_section(summary["peak_rss_mb"], summary["measurement_wall_s"]), *projection_section(summary), *trained_section(summary),
             *footer(summary)]
    return "\n".join(lines) + "\n"


def render_vizdoom(summary: dict) -> str:
    doom, versions = summary["vizdoom"], summary["versions"]
    each = ", ".join(f"{f:,.1f}" for f in doom["elf_workers_fps_each"])
    lines = [
        f"igx bench --vizdoom: {doom['env_id']}, each measurement in processes pinned to one core "
        "(the engines with them), one torch thread",
        f"  env steps/s per core, {doom['env_engines']} engines:  {doom['env_steps_per_s_per_core']:,.0f}",
        f"  ELF training, one worker:               {doom['elf_one_worker_fps']:,.1f} frames/s "
        f"(one update = {doom['elf_frames_per_update']:,} frames; a 2^21-frame run: {doom['hours_per_run_one_worker']:,.1f} h)",
        *[f"  ELF training, {lever['undone']}: {lever['fps_without']:,.1f} frames/s "
          f"(the lever {name}: {lever['speedup']:.2f}x)" for name, lever in doom["levers"].items()],
        *([f"  ELF training, bf16:                     {doom['elf_one_worker_fps_bf16']:,.1f} frames/s "
           f"({doom['bf16_speedup']:.2f}x fp32's; a 2^21-frame run: {doom['hours_per_run_one_worker_bf16']:,.1f} h)"]
          if "elf_one_worker_fps_bf16" in doom else []),
        f"  ELF training, {doom['elf_workers']} workers side by side:   {doom['elf_workers_fps_total']:,.1f} frames/s "
        f"in all ({each} each, cores {doom['elf_workers_cores']})",
        f"  peak RSS: {doom['peak_rss_mb']['one_worker']:.0f} MiB one worker; "
        f"{', '.join(f'{mb:.0f}' for mb in doom['peak_rss_mb']['side_by_side'])} MiB side by side",
        *vizdoom_arithmetic_lines(doom.get("arithmetic")),
        "Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items() if k not in ("platform", "cpu")),
        f"Machine: {versions['cpu']}; {versions['platform']}",
        instruction_set(summary["threads"]),
    ]
    return "\n".join(lines) + "\n"


def vizdoom_arithmetic_lines(arithmetic: dict | None) -> list[str]:
    """The counted arithmetic and the ceiling it puts on ELF's frames/s on this core."""
    if not arithmetic:
        return []
    ops = ", ".join(f"{op} {gflop:,.0f}" for op, gflop in sorted(arithmetic["gflop_per_update_by_op"].items(),
                                                                 key=lambda item: -item[1]))
    lines = [f"  arithmetic (counted, igx.bench.arithmetic): {arithmetic['mflop_per_frame']:,.1f} MFLOP a frame "
             f"(GFLOP an update: {ops})"]
    for precision in ("fp32", "bf16"):
        if precision in arithmetic:
            c = arithmetic[precision]
            lines.append(f"  {precision}: this core's product peak {c['gemm_peak_gflops']:,.1f} GFLOP/s -> at most "
                         f"{c['ceiling_fps_learning']:,.1f} frames/s learning alone, {c['ceiling_fps_with_env']:,.1f} "
                         f"with the engines on the same core; measured {c['measured_fps']:,.1f} "
                         f"({c['achieved_gflops']:,.1f} GFLOP/s, {100 * c['share_of_peak']:.0f}% of the peak)")
    return lines
