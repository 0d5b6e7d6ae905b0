"""Writing the registry's runs out: tidy curves (CSV, Parquet), portable bundles (and importing
them), TensorBoard event files, MLflow runs. Reads through igx.runs; never imports torch, except
to place a bundle's checkpoints."""

from pathlib import Path

from igx.errors import ConfigError


def writable_file(path: Path, what: str) -> Path:
    """`path` made absolute, or a ConfigError naming why a file cannot be written there (a
    directory, or a missing directory) and what is valid; checked before anything is read."""
    target = path.expanduser().absolute()
    if target.is_dir():
        raise ConfigError(f"cannot write {what} {target}: it is a directory; give a file path")
    if not target.parent.is_dir():
        raise ConfigError(f"cannot write {what} {target}: its directory does not exist; "
                          "give a file path in an existing directory")
    return target
