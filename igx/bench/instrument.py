"""Where the wall time goes, measured from outside: timed wrappers around methods of live objects.

The trainer is not edited. Inside the measuring child only, methods of the trainer's instances
(collector, env, networks, optimisers) and a few library entry points (``Tensor.backward``,
``clip_grad_norm_``, igx's loss-term table) are replaced by wrappers that add their wall time to
a nested section path such as ``update/collect/env_step``. A section's time includes its
children's; ``other`` is what no wrapped call covers (Python glue, indexing, bookkeeping).
"""

from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from typing import Callable, Iterator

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


class SectionTimer:
    """Inclusive wall time and call count per nested section path."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.stack: list[str] = []
        self.restore: list[Callable[[], None]] = []

    def wrap(self, function: Callable, name: str) -> Callable:
        def timed(*args, **kwargs):
            self.stack.append(name)
            path = "/".join(self.stack)
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[path] += time.perf_counter() - start
                self.calls[path] += 1
                self.stack.pop()

        return timed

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

    def clear(self) -> None:
        self.seconds.clear()
        self.calls.clear()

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
    """Time backward passes and gradient clipping wherever they are called from."""
    import torch

    from igx.agents import stacked

    timer.patch(torch.Tensor, "backward", "backward")
    timer.patch(torch.autograd, "grad", "backward")  # the stacked path's backward
    timer.patch(torch.nn.utils, "clip_grad_norm_", "clip_grad_norm")
    timer.patch(stacked, "clip_grad_norms", "clip_grad_norm")
    try:
        yield
    finally:
        timer.undo()


def instrument_igx(timer: SectionTimer, trainers: list) -> None:
    """Wrap the update pieces of trainers stepped together (one: a lone run): the group functions,
    the trainers' instances, and the loss-term table of this process."""
    from igx.agents import group, group_rollout, optimise, rollout, stacked, terms, weights

    timer.patch(group, "update_group", "update")
    timer.patch(optimise, "optimise", "optimise")  # one loop for both kinds of learner
    timer.patch(group, "collect_group", "collect")
    timer.patch(group.GroupAnswer, "__call__", "forward")  # recurrent networks, seed by seed
    timer.patch(group.GroupAnswer, "all", "forward")  # feed-forward: every seed in one pass
    timer.patch(group.GroupAnswer, "one", "forward")
    timer.patch(group.GroupEnvs, "step", "env_step")  # a group's env sets, joined or one by one
    timer.patch(group.GroupEnvs, "step_stacked", "env_step")
    timer.patch(group_rollout.GroupEpisodes, "track", "track_episodes")
    for policy_type in {type(state.collector.policy) for trainer in trainers for state in trainer.streams}:
        timer.patch(policy_type, "act_stacked", "act")
    timer.patch(stacked.StackedAdam, "step", "adam_step")
    timer.patch(rollout, "pick", "log_prob")
    timer.patch(rollout, "to_tensors", "to_tensors")
    timer.patch(optimise, "weighted_loss", "weighted_loss")
    timer.patch_table(terms.LOSS_TERMS, "loss_terms")
    timer.patch_table(weights.WEIGHTS, "loss_weights")
    for trainer in trainers:
        timer.patch(trainer, "advantages", "advantages")
        for network in trainer.networks.values():
            timer.patch(network, "forward", "forward")
            timer.patch(network, "outputs", "forward")
        for state in trainer.streams:
            timer.patch(state.collector, "track_episodes", "track_episodes")  # recurrent networks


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
                     layout: dict[str, tuple[str, ...]]) -> dict:
    """The report of the median window (by wall time per update) of `repeats` timed windows.

    The median window is reported whole, rather than a median per section, so that its shares
    still add up to its wall time.
    """
    reports = []
    with library_sections(timer):
        for _ in range(repeats):
            timer.clear()
            updates, wall, _ = timed_run(step, seconds)
            reports.append(timer.report(updates, wall, layout))
    reports.sort(key=lambda r: r["wall_ms_per_update"])
    chosen = reports[(len(reports) - 1) // 2]
    return {**chosen, "windows_wall_ms_per_update": [r["wall_ms_per_update"] for r in reports]}
