"""Errors meant for the person at the terminal.

An `IgxError` carries a one-line message that says what is wrong and, where it can, what to do;
the CLI prints it without a traceback and exits with status 2. Anything else that escapes is a bug.
"""


class IgxError(Exception):
    """A user-facing error: one line, no traceback, exit status 2."""


class ConfigError(IgxError):
    """The environment or the configuration is unusable (IGX_HOME, IGX_DATABASE_URL, --set ...)."""


class RegistryError(IgxError):
    """The registry cannot be opened or cannot do what was asked (read-only, wrong schema ...)."""


class UnknownRun(IgxError):
    """A run id or id prefix matches no run, or more than one."""
