"""Errors meant for the person at the terminal.

An `IgxError` carries a one-line message that says what is wrong and, where it can, what to do;
the CLI prints it without a traceback and exits with status 2. Anything else that escapes is a bug.

`ClaimLost` is the one error here that is not an `IgxError`: the trainer (`igx.agents.loop`) and
the registry (`igx.runs`) both handle it, and this module is one both may import.
"""


class IgxError(Exception):
    """A user-facing error: one line, no traceback, exit status 2."""


class ConfigError(IgxError):
    """The environment or the configuration is unusable (IGX_HOME, IGX_DATABASE_URL, --set ...)."""


class RegistryError(IgxError):
    """The registry cannot be opened or cannot do what was asked (read-only, wrong schema ...)."""


class UnknownRun(IgxError):
    """A run id or id prefix matches no run, or more than one."""


class ClaimLost(Exception):
    """A worker's claim on a run is gone (the run was requeued, taken over or deleted): every write
    of a running run is fenced by its claim token, and a worker that gets this stops that run at
    once without touching its files. Not an IgxError: no person typed anything wrong."""

    def __init__(self, run_id: str, what: str):
        super().__init__(f"run {run_id}: the claim on it is gone (taken over, requeued or deleted); cannot {what}")
        self.run_id = run_id
