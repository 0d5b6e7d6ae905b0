"""Where the wall time goes: igx's own timing sections, and timed wrappers around SB3's methods.

igx's update path marks its seams itself (`igx.agents.sections`: ``update/collect/env_step``,
``update/optimise/backward`` ...); the bench only installs a recorder for its timed windows, so
every call is booked wherever it is made from. SB3 is not igx's to edit: inside SB3's measuring
child its methods (and torch's backward and gradient clipping, which it calls) are replaced by
wrappers that add their wall time to the same kind of nested section path. A section's time
includes its children's; ``other`` is what no section covers (Python glue, indexing, bookkeeping).
"""

from __future__ import annotations

import contextlib
import time
from typing import Callable, Iterator

from igx.agents.sections import Recorder
from igx.bench.timing import timed_run

# Section paths summed into each top-level share (a leading "-" subtracts a path: a parent's time
# less its children's); what is left of the wall time is "other".
ACTING = ("collect/forward", "collect/act", "collect/log_prob")
IGX_SHARES = {
    "optimise": ("update/optimise",),
    "advantages": ("update/advantages",),
    "env_step": ("update/collect/env_step",),
    "acting": tuple(f"update/{p}" for p in ACTING),
    "collect_other": ("update/collect", *(f"-update/{p}" for p in ("collect/env_step", *ACTING))),
}
SB3_SHARES = {
    "optimise": ("optimise",),
    "advantages": ("collect/advantages",),
    "env_step": ("collect/env_step",),
    "acting": ("collect/forward",),
    "collect_other": ("collect", "-collect/env_step", "-collect/forward", "-collect/advantages"),
}


class SectionTimer(Recorder):
    """A section recorder that can also time other code's methods by wrapping them (SB3's)."""

    def __init__(self):
        super().__init__()
        self.restore: list[Callable[[], None]] = []

    def wrap(self, function: Callable, name: str) -> Callable:
        def timed(*args, **kwargs):
            with self.booking(name):
                return function(*args, **kwargs)

        return timed

    @contextlib.contextmanager
    def booking(self, name: str) -> Iterator[None]:
        self.path.append(name)
        key = "/".join(self.path)
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[key] += time.perf_counter() - start
            self.calls[key] += 1
            self.path.pop()

    def patch(self, owner, attribute: str, name: str) -> None:
        """Time `owner.attribute` under `name` until `undo()`; an instance keeps its own override."""
        had_own = attribute in getattr(owner, "__dict__", {})
        original = getattr(owner, attribute)
        setattr(owner, attribute, self.wrap(original, name))
        # classes and modules own what they define; an instance only shadows its class's method
        self.restore.append((lambda: setattr(owner, attribute, original)) if had_own
                            else (lambda: delattr(owner, attribute)))

    def patch_table(self, table: dict, name: str) -> None:
        originals = dict(table)
        table.update({key: self.wrap(fn, name) for key, fn in originals.items()})
        self.restore.append(lambda: table.update(originals))

    def undo(self) -> None:
        while self.restore:
            self.restore.pop()()

    def report(self, units: int, total_seconds: float, layout: dict[str, tuple[str, ...]]) -> dict:
        """Shares of `total_seconds` per layout entry, and ms / calls per unit (update) per path."""
        shares = {name: max(self.sum_paths(paths), 0.0) / total_seconds for name, paths in layout.items()}
        shares["other"] = max(1.0 - sum(shares.values()), 0.0)
        return {
            "shares": shares,
            "ms_per_update": {p: 1000.0 * s / units for p, s in sorted(self.seconds.items())},
            "calls_per_update": {p: c / units for p, c in sorted(self.calls.items())},
            "wall_ms_per_update": 1000.0 * total_seconds / units,
        }

    def sum_paths(self, paths: tuple[str, ...]) -> float:
        return sum(-self.seconds.get(p[1:], 0.0) if p.startswith("-") else self.seconds.get(p, 0.0) for p in paths)


@contextlib.contextmanager
def library_sections(timer: SectionTimer) -> Iterator[None]:
    """Time backward passes and gradient clipping wherever SB3 calls them."""
    import torch

    timer.patch(torch.Tensor, "backward", "backward")
    timer.patch(torch.nn.utils, "clip_grad_norm_", "clip_grad_norm")
    try:
        yield
    finally:
        timer.undo()


@contextlib.contextmanager
def igx_sections(timer: SectionTimer) -> Iterator[None]:
    """Book igx's own timing sections into `timer` while the block runs."""
    from igx.agents import sections

    with sections.recording(timer):
        yield


def instrument_sb3(timer: SectionTimer, model) -> None:
    """Wrap one SB3 PPO's rollout collection and training pieces."""
    timer.patch(model, "collect_rollouts", "collect")
    timer.patch(model, "train", "optimise")
    timer.patch(model.env, "step", "env_step")
    timer.patch(model.policy, "forward", "forward")
    timer.patch(model.policy, "evaluate_actions", "forward")
    timer.patch(model.rollout_buffer, "add", "buffer_add")
    timer.patch(model.rollout_buffer, "compute_returns_and_advantage", "advantages")
    timer.patch(model.policy.optimizer, "step", "adam_step")
    timer.patch(model.policy.optimizer, "zero_grad", "zero_grad")


def profiled_windows(timer: SectionTimer, step: Callable[[], object], seconds: float, repeats: int,
                     layout: dict[str, tuple[str, ...]], booking=library_sections) -> dict:
    """The report of the median window (by wall time per update) of `repeats` timed windows.

    The median window is reported whole, rather than a median per section, so that its shares
    still add up to its wall time.
    """
    reports = []
    with booking(timer):
        for _ in range(repeats):
            timer.clear()
            updates, wall, _ = timed_run(step, seconds)
            reports.append(timer.report(updates, wall, layout))
    reports.sort(key=lambda r: r["wall_ms_per_update"])
    chosen = reports[(len(reports) - 1) // 2]
    return {**chosen, "windows_wall_ms_per_update": [r["wall_ms_per_update"] for r in reports]}
