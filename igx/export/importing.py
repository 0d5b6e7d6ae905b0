"""Importing a bundle: its checkpoints placed in this registry's storage, then its runs written
(igx.runs.imports, one transaction).

A checkpoint goes to `<storage>/<run id>/<its file name>` with its sha256 beside it, written
atomically as a worker writes its own (igx.runs.checkpoints), so that `igx resume` and
`igx replay` find it where they look. A file already there with the same content is used as it
is; one with other content is a conflict. A refused import removes the files it placed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from igx.errors import ConfigError
from igx.export.bundle import BundleError, sha256_of_file
from igx.export.bundle_reader import Bundle
from igx.runs.imports import Arrival, ImportConflict, ImportReport, import_runs


@dataclass
class ImportResult:
    report: ImportReport
    checkpoints_placed: list[Path] = field(default_factory=list)


def import_bundle(registry, path: Path, storage_root: Path) -> ImportResult:
    """Import the bundle at `path` into `registry`, its checkpoints under `storage_root/<run id>/`.
    All or nothing: on a conflict or a damaged bundle no row is written and the checkpoint files
    this import placed are removed again."""
    with Bundle(path.expanduser().absolute()) as bundle:
        placement = CheckpointPlacement(bundle, storage_root)
        try:
            placement.place_all()

            def arrivals() -> Iterator[Arrival]:
                for data, _ in bundle.runs():
                    yield Arrival(data, placement.placed.get(data.id))

            report = import_runs(registry, arrivals, source=bundle.source)
        except BaseException:
            placement.undo()
            raise
    return ImportResult(report, placement.created_files())


class CheckpointPlacement:
    """The bundle's checkpoints, written under `storage_root` before any row; `undo` takes them back."""

    def __init__(self, bundle: Bundle, storage_root: Path):
        self.bundle = bundle
        self.root = storage_root
        self.placed: dict[str, str] = {}  # run id -> its checkpoint's path here
        self._files: list[Path] = []  # written by this placement, in order
        self._folders: list[Path] = []  # created by this placement

    def place_all(self) -> None:
        wanted = [(row, member) for row, _, member in self.bundle.run_rows() if member is not None]
        if not wanted:
            return
        from igx.runs.checkpoints import digest_path, write_atomically  # torch: only when there are some

        for row, member in wanted:
            target = self.root / row["id"] / Path(member).name
            expected = row["checkpoint_sha256"]
            if target.exists():
                if sha256_of_file(target) != expected:
                    raise ImportConflict(f"{target} already holds another checkpoint of run {row['id']}; nothing imported")
                self.placed[row["id"]] = str(target)
                continue
            payload = self.bundle.read_member(member)
            if expected is None or hashlib.sha256(payload).hexdigest() != expected:
                raise BundleError(f"bundle {self.bundle.path} is damaged: {member} is not the checkpoint its run recorded")
            try:
                self._make_folder(target.parent)
                for path, content in ((digest_path(target), expected.encode()), (target, payload)):
                    self._files.append(path)
                    write_atomically(path, content)
            except OSError as exc:
                raise ConfigError(f"cannot write checkpoint {target}: {exc.strerror or exc}; nothing imported") from exc
            self.placed[row["id"]] = str(target)

    def _make_folder(self, folder: Path) -> None:
        missing = [folder, *folder.parents]
        missing = [path for path in missing if not path.exists()]
        folder.mkdir(parents=True, exist_ok=True)
        self._folders.extend(sorted(missing, key=lambda path: len(path.parts), reverse=True))

    def created_files(self) -> list[Path]:
        return [path for path in self._files if path.suffix == ".pt"]

    def undo(self) -> None:
        for path in reversed(self._files):
            path.unlink(missing_ok=True)
        for folder in self._folders:  # deepest first
            try:
                folder.rmdir()
            except OSError:
                pass  # not empty: something else lives there now
        self._files.clear()
        self._folders.clear()
        self.placed.clear()
