"""What a claim's verdict rests on, and whether it is enough to give one.

A verdict other than *insufficient evidence* needs every cell it compares to hold at least
`Gates.min_seeds` seeds and, per run, at least `Gates.min_frames_fraction` of the paper's frames
(`grid.paper_protocol`), in igx's default configuration unless the user named the groups; the two
sides of a comparison must share their frame budget, evaluation schedule and episodes. Below the
gates a part says why and which `igx run` line would make it decidable; a verdict reached below
the paper's full protocol carries "(reduced: ...)" in its own text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from igx.report import grid
from igx.report.cells import Cell

# Keys that are the protocol (checked by the gates and the comparability rules on their own) or
# how a run computes rather than what it learns: neither is a departure from the default configuration.
PROTOCOL_KEYS = frozenset({"algo", "env", "frames", "eval_every", "eval_episodes", "eval_pool"})
EXECUTION_KEYS = frozenset({"precision"})
DEFAULT_MIN_SEEDS = 3
DEFAULT_MIN_FRAMES_FRACTION = 0.5


@dataclass(frozen=True)
class Gates:
    """The least evidence a verdict needs, per compared cell."""

    min_seeds: int = DEFAULT_MIN_SEEDS
    min_frames_fraction: float = DEFAULT_MIN_FRAMES_FRACTION
    named_groups: bool = False  # the user picked the groups: other configurations may be compared

    def min_frames(self, env: str) -> int | None:
        protocol = grid.paper_protocol(env)
        return None if protocol is None else math.ceil(self.min_frames_fraction * protocol[0])

    def to_json(self) -> dict:
        return {"min_seeds": self.min_seeds, "min_frames_fraction": self.min_frames_fraction,
                "named_groups": self.named_groups}


def departures(config: dict, defaults: dict) -> tuple[str, ...]:
    """'key=value' for every learning key whose value is not igx's default (keys the defaults do
    not know, such as a test's minimal configuration, are not departures)."""
    skipped = PROTOCOL_KEYS | EXECUTION_KEYS
    return tuple(f"{key}={config[key]}" for key in sorted(config)
                 if key in defaults and key not in skipped and config[key] != defaults[key])


def frames_text(frames: int) -> str:
    """2^20 -> '1048576 (2^20)'; other counts as they are."""
    exponent = math.log2(frames) if frames > 0 else 0.5
    return f"{frames} (2^{int(exponent)})" if exponent.is_integer() else str(frames)


def eval_every(cell: Cell) -> int | None:
    """The evaluation interval: the configuration's, else the schedule's most common step."""
    if "eval_every" in cell.config:
        return int(cell.config["eval_every"])
    steps = [b - a for a, b in zip(cell.schedule, cell.schedule[1:]) if a > 0 or len(cell.schedule) == 2]
    return max(set(steps), key=steps.count) if steps else None


def schedule_text(cell: Cell) -> str:
    every = eval_every(cell)
    episodes = "/".join(str(e) for e in cell.episode_counts()) or "?"
    start = "from 0, " if cell.schedule and cell.schedule[0] == 0 else ""
    return f"evaluated {start}every {every} frames to {cell.last_frame}, {episodes} episodes"


def shortfalls(cell: Cell, gates: Gates) -> list[str]:
    """Why this cell cannot carry a verdict ([] when it can)."""
    reasons = []
    label = f"{cell.algo} on {cell.env}"
    if cell.n_seeds < gates.min_seeds:
        reasons.append(f"{label}: {cell.n_seeds} seed{'s' if cell.n_seeds != 1 else ''}, needs at least "
                       f"{gates.min_seeds} (--min-seeds)")
    needed = gates.min_frames(cell.env)
    if needed is not None and cell.last_frame < needed:
        protocol = grid.paper_protocol(cell.env)[0]
        reasons.append(f"{label}: evaluated to {cell.last_frame} frames, needs at least {needed} "
                       f"({gates.min_frames_fraction:g} of the paper's {frames_text(protocol)}, --min-frames-fraction)")
    if cell.departures and not gates.named_groups:
        reasons.append(f"{label} [group {cell.group}]: not igx's default configuration ("
                       f"{', '.join(cell.departures)}); name its groups with --group to compare it anyway")
    return reasons


def mismatches(a: Cell, b: Cell) -> list[str]:
    """Why two cells cannot be compared ([] when they can)."""
    pair = f"{a.algo} vs {b.algo} on {a.env}"
    reasons = []
    if a.frames_total != b.frames_total:
        reasons.append(f"{pair}: frame budgets differ ({a.frames_total} vs {b.frames_total})")
    if a.schedule != b.schedule:
        reasons.append(f"{pair}: evaluation schedules differ ({schedule_text(a)} vs {schedule_text(b)})")
    elif a.episode_counts() != b.episode_counts():
        reasons.append(f"{pair}: evaluation episodes differ ({a.episode_counts()} vs {b.episode_counts()})")
    return reasons


def protocol_shortfall(cells: list[Cell]) -> str | None:
    """'3 seeds, 524288 frames' where the cells fall below the paper's full protocol, else None."""
    seeds, frames = [], []
    for cell in cells:
        protocol = grid.paper_protocol(cell.env)
        if protocol is None:
            continue
        if cell.n_seeds < protocol[1]:
            seeds.append(cell.n_seeds)
        if cell.last_frame < protocol[0]:
            frames.append(cell.last_frame)
    words = []
    if seeds:
        words.append(f"{min(seeds)} seeds" if len(set(seeds)) == 1 else f"{min(seeds)}-{max(seeds)} seeds")
    if frames:
        words.append(f"{min(frames)} frames" if len(set(frames)) == 1 else f"{min(frames)}-{max(frames)} frames")
    return ", ".join(words) or None


def run_command(env: str, algo: str, gates: Gates, cell: Cell | None, like: Cell | None) -> str:
    """The `igx run` line that would let (env, algo) carry a verdict: enough seeds; the paper's
    frames where the runs are too short (else the group's own budget, so new seeds join it); the
    evaluation schedule of `like` (the other side of the comparison) or of the cell itself."""
    protocol = grid.paper_protocol(env)
    seeds = max(gates.min_seeds, cell.n_seeds if cell is not None else 0)
    keep_group = (cell is not None and not cell.departures and cell.frames_total
                  and (gates.min_frames(env) is None or cell.last_frame >= gates.min_frames(env)))
    if keep_group:
        frames, source = cell.frames_total, cell
    else:
        frames, source = (protocol[0] if protocol else None), like or cell
    words = ["igx run", "--algo", algo, "--env", env, "--seeds", str(seeds)]
    if frames:
        words += ["--frames", str(frames)]
    for key, flag in (("eval_every", "--eval-every"), ("eval_episodes", "--eval-episodes")):
        if source is not None and key in source.config:
            words += [flag, str(source.config[key])]
    if source is not None and source.config.get("precision", "fp32") != "fp32":
        words += ["--precision", str(source.config["precision"])]
    return " ".join(words)


def cell_facts(cell: Cell) -> dict:
    """The evidence of one cell, as the claims report shows it."""
    protocol = grid.paper_protocol(cell.env)
    return {"env": cell.env, "algo": cell.algo, "group": cell.group, "seeds": cell.n_seeds,
            "frames": cell.last_frame, "frames_total": cell.frames_total, "eval_every": eval_every(cell),
            "episodes": list(cell.episode_counts()), "points": len(cell.frames),
            "paper_frames": protocol[0] if protocol else None, "paper_seeds": protocol[1] if protocol else None,
            "frames_fraction": round(cell.last_frame / protocol[0], 4) if protocol else None,
            "departures": list(cell.departures)}
