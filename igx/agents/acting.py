"""A collection's acting pass computed once per seed and distinct input (feed-forward networks).

Nothing learns while a group collects, so a feed-forward network's outputs on an input are the
same at every step of a collection; and a Minigrid collection shows few distinct inputs (a 3x3
view and a remembered colour): a 16-env, 128-step rollout of a fresh network a few dozen, of a
trained one a few hundred, against 2,048 rows. `ActingTable` keeps each seed's outputs by input
key (the network's own `input_keys`: equal exactly where the inputs are) and runs the network only
on inputs that seed has not met yet in this collection. A seed meets mostly what it met in its
previous update, so a table starts with those inputs computed in one pass (`prefill`, from what
the last table handed its trainer, `met_inputs`; a checkpoint keeps them, so a resumed run
prefills as the uninterrupted one): one pass of a few dozen rows a seed costs about what a pass
of a few does, and it replaces most of the collection's passes.

Rounding must not depend on the group (docs/design.md "The group invariant: results do not depend
on how a run is trained"; docs/decisions.md "A collection acts once per seed and distinct input"):
a seed's new inputs are padded to its own bucket and run with the seeds of the same bucket as one
stack, exactly as the minibatches' distinct pass does (`igx.agents.distinct.stack_buckets`), so
each output is computed in shapes that its own seed's data decides (a prefill's too: its rows
are its own seed's previous inputs). A table lives as long as its
`GroupAnswer`: one update's collections (ELF's two streams share it; nothing learns between them).
tests/agents/test_acting.py checks the table against the full pass (each row its own seed's
output of its own input, to rounding) and tests/agents/test_together.py trains a seed alone and
in a group bit for bit with it on.
"""

from __future__ import annotations

import numpy as np
import torch

from igx.agents import stacked
from igx.agents.distinct import bucket_outputs, stack_buckets


NONE_NEW = torch.zeros(0, dtype=torch.int64)  # a seed's new inputs at a step that shows it none (read only)


class ActingTable:
    """One network's acting outputs over one collection: (logits, values) per seed and input key,
    in fp32, computed where a seed meets an input for the first time."""

    def __init__(self, network, params: stacked.Params, precision: str):
        self.network, self.params, self.precision = network, params, precision
        self.slots: list[dict[int, int]] | None = None  # per seed: input key -> row of the table
        self.logits = self.values = None
        self.inputs: list[dict[str, torch.Tensor]] = []  # the table's inputs, pieces in row order
        self.met: list[np.ndarray] = []  # the keys (S, N) of every step's rows

    def prefill(self, known: list[dict[str, torch.Tensor] | None]) -> None:
        """Compute, before the first step, each seed's inputs `known` from its previous update's
        collections (`met_inputs`; None or no rows: nothing), in one pass: most of what a seed
        meets, it met last time, and one pass of many rows costs about what one of a few does
        (docs/decisions.md "A collection acts once per seed and distinct input")."""
        self.slots = [{} for _ in known]
        counts = [0 if rows is None else len(next(iter(rows.values()))) for rows in known]
        if not any(counts):
            return
        given = [rows for rows, count in zip(known, counts) if count]
        flat = {key: torch.cat([rows[key] for rows in given]) for key in given[0]}
        keys = self.network.input_keys({k: v.numpy() for k, v in flat.items()}).tolist()
        fresh, start = [], 0
        for seed, count in enumerate(counts):
            for row in range(start, start + count):
                self.slots[seed][keys[row]] = row
            fresh.append(torch.arange(start, start + count))
            start += count
        self.add({k: v.unsqueeze(0) for k, v in flat.items()}, fresh)

    def outputs(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits (S, N, A), values (S, N)) of each seed's network on its rows of obs (S, N, ...)."""
        seeds, rows = next(iter(obs.values())).shape[:2]
        flat = {k: v.reshape(seeds * rows, *v.shape[2:]) for k, v in obs.items()}
        keys = self.network.input_keys({k: v.numpy() for k, v in flat.items()}).reshape(seeds, rows)
        if self.slots is None:
            self.slots = [{} for _ in range(seeds)]
        self.met.append(keys)
        slots, fresh = self.look_up(keys)
        if any(len(mine) for mine in fresh):
            self.add(obs, fresh)
        where = torch.from_numpy(slots.reshape(-1))
        return (self.logits.index_select(0, where).reshape(seeds, rows, -1),
                self.values.index_select(0, where).reshape(seeds, rows))

    def look_up(self, keys: np.ndarray) -> tuple[np.ndarray, list[torch.Tensor]]:
        """Each row's table row, new inputs given the next rows in seed order; and each seed's
        new inputs as flat row indices s * N + row (the first row showing each)."""
        seeds, rows = keys.shape
        found, fresh, next_slot = [], [], self.size()
        for seed, (known, mine) in enumerate(zip(self.slots, keys.tolist())):
            mine_found, new = [known.get(key) for key in mine], []  # most steps meet nothing new
            for row in [row for row, slot in enumerate(mine_found) if slot is None]:
                slot = known.get(mine[row])  # a row before this one may have met the key just now
                if slot is None:
                    slot = known[mine[row]] = next_slot
                    next_slot += 1
                    new.append(seed * rows + row)
                mine_found[row] = slot
            found.append(mine_found)
            fresh.append(torch.tensor(new, dtype=torch.int64) if new else NONE_NEW)
        return np.array(found, dtype=np.int64).reshape(seeds, rows), fresh

    def add(self, obs: dict[str, torch.Tensor], fresh: list[torch.Tensor]) -> None:
        """Compute the seeds' new inputs in their buckets and append them to the table in seed
        order (the order `look_up` gave them their rows)."""
        seeds = len(fresh)
        buckets, place = stack_buckets(fresh)
        with stacked.precision_context(self.precision):
            pieces = bucket_outputs(self.network, self.params, obs, buckets, seeds)
        logits = torch.cat([piece[0].float().reshape(-1, piece[0].shape[-1]) for piece in pieces])
        values = torch.cat([piece[1].float().reshape(-1) for piece in pieces])
        order = torch.cat([place[seed] + torch.arange(len(mine)) for seed, mine in enumerate(fresh)])
        new_logits, new_values = logits.index_select(0, order), values.index_select(0, order)
        rows = torch.cat(fresh)  # the new inputs themselves, in the same order: what `met_inputs` reads
        self.inputs.append({k: v.reshape(-1, *v.shape[2:]).index_select(0, rows) for k, v in obs.items()})
        if self.logits is None:
            self.logits, self.values = new_logits, new_values
        else:
            self.logits, self.values = torch.cat([self.logits, new_logits]), torch.cat([self.values, new_values])

    def size(self) -> int:
        return 0 if self.values is None else len(self.values)

    def met_inputs(self) -> list[dict[str, torch.Tensor] | None]:
        """Each seed's distinct inputs met in this table's collections, in key order (None where
        it met none): what the table of its next update prefills."""
        if not self.met or self.values is None:
            return [None] * len(self.slots or [])
        inputs = {key: torch.cat([piece[key] for piece in self.inputs]) for key in self.inputs[0]}
        steps = np.stack(self.met, axis=1)  # (S, steps, N)
        met = []
        for known, mine in zip(self.slots, steps):
            where = torch.tensor([known[key] for key in np.unique(mine).tolist()], dtype=torch.int64)
            met.append({key: value.index_select(0, where) for key, value in inputs.items()})
        return met
