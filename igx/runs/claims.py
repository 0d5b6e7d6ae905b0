"""The registry as one worker's claims see it: every write for a run carries its claim token.

A claim is what `Registry.claim` hands a worker: the run's `claim_token`, replaced whenever the
run is requeued (resume, a takeover of a stalled run) and gone with the row (`igx rm`). Each write
below is conditional on the token in the same transaction, so a worker that lost its run (paused
past its heartbeat, partitioned from the database, taken over) gets `ClaimLost` instead of writing
over the worker that holds the run now. The sink and the checkpointer take this object where they
would take the registry: the fence is in one place, not in every caller.
"""

from __future__ import annotations

from igx.runs.records import Evaluation, Run


class ClaimedRegistry:
    def __init__(self, registry, runs: list[Run]):
        self.registry = registry
        self.tokens = {run.id: run.claim_token for run in runs}

    def get(self, run_id: str) -> Run:
        return self.registry.get(run_id)

    def set_log_path(self, run_id: str, path: str) -> None:
        self.registry.set_log_path(run_id, path, claim=self.tokens[run_id])

    def add_metrics(self, run_id: str, rows: list[tuple[str, int, float]]) -> None:
        self.registry.add_metrics(run_id, rows, claim=self.tokens[run_id])

    def add_evaluations(self, run_id: str, rows: list[Evaluation]) -> None:
        self.registry.add_evaluations(run_id, rows, claim=self.tokens[run_id])

    def update_progress(self, run_id: str, *, frames: int, last_eval_return: float | None = None) -> None:
        self.registry.update_progress(run_id, frames=frames, last_eval_return=last_eval_return,
                                      claim=self.tokens[run_id])

    def record_checkpoint(self, run_id: str, *, path: str, sha256: str, frames: int) -> None:
        self.registry.record_checkpoint(run_id, path=path, sha256=sha256, frames=frames, claim=self.tokens[run_id])

    def set_status(self, run_id: str, status: str, *, error: str | None = None, message: str | None = None) -> Run:
        return self.registry.set_status(run_id, status, error=error, message=message, claim=self.tokens[run_id])

    def release(self, run_id: str) -> None:
        """This worker is done with the run (it ended or left its group): no more heartbeats.
        A new dict, not a change in place: the heartbeat thread may be reading the old one."""
        self.tokens = {rid: token for rid, token in self.tokens.items() if rid != run_id}

    def heartbeat(self, progress):
        return self.registry.heartbeat(self.tokens, progress)

    def stop_requests(self):
        return self.registry.stop_requests(self.tokens)
