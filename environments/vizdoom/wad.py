"""The PWAD igx generates for each Monster Room, and where it is cached.

Layout (docs/reference.md "ViZDoom map recipe"): a 12-byte header (``b"PWAD"``, lump count, directory
offset), the lump data back to back, then one 16-byte directory entry per lump (offset, size,
name padded with NUL). Lumps, in order:

* ``DECORATE``: ``DeadlyRocket``, a 1000-damage rocket (splash 1000 within 128 units) that replaces
  the Cyberdemon's, so one hit kills in the engine too (docs/decisions.md "One hit kills": stock
  rockets can leave the player alive after a splash hit);
* ``MAP01`` (marker), ``TEXTMAP``, ``ENDMAP``: the map with the monster of side 0 (original map "a");
* ``MAP02``, ``TEXTMAP``, ``ENDMAP``: side 1 (map "b").

No nodes, BLOCKMAP or REJECT: ViZDoom's engine builds the nodes at load time. Which map is loaded
picks the monster side, so both variants live in one WAD (runtime skill changes cannot do it).

The WAD is generated at first use into ``$XDG_CACHE_HOME/igx/vizdoom/`` (``~/.cache`` when unset;
a temporary directory if that is not writable), named by the layout and a hash of its bytes, and
written atomically, so concurrent workers never read a partial file.
"""

from __future__ import annotations

import hashlib
import os
import struct
import tempfile
from pathlib import Path

from environments.vizdoom.layouts import get_layout
from environments.vizdoom.udmf import build_map, textmap

DECORATE = """\
ACTOR DeadlyRocket : Rocket replaces Rocket
{
  Damage 1000
  States
  {
  Death:
    MISL B 8 Bright A_Explode(1000, 128)
    MISL C 6 Bright
    MISL D 4 Bright
    Stop
  }
}
"""
MAP_NAMES = ("MAP01", "MAP02")  # side 0 (map "a"), side 1 (map "b")
HEADER = struct.Struct("<4sii")
DIRECTORY_ENTRY = struct.Struct("<ii8s")


def pack_wad(lumps: list[tuple[str, bytes]]) -> bytes:
    """A PWAD holding ``lumps`` (name, data) in order."""
    data = b"".join(payload for _, payload in lumps)
    directory, offset = [], HEADER.size
    for name, payload in lumps:
        directory.append(DIRECTORY_ENTRY.pack(offset, len(payload), name.encode("ascii")))
        offset += len(payload)
    return HEADER.pack(b"PWAD", len(lumps), HEADER.size + len(data)) + data + b"".join(directory)


def unpack_wad(wad: bytes) -> list[tuple[str, bytes]]:
    """The lumps of a WAD, in directory order (the inverse of ``pack_wad``)."""
    kind, count, directory = HEADER.unpack_from(wad)
    if kind not in (b"PWAD", b"IWAD"):
        raise ValueError(f"not a WAD: {kind!r}")
    lumps = []
    for i in range(count):
        offset, size, name = DIRECTORY_ENTRY.unpack_from(wad, directory + i * DIRECTORY_ENTRY.size)
        lumps.append((name.rstrip(b"\0").decode("ascii"), wad[offset:offset + size]))
    return lumps


def wad_lumps(layout_id: str, window_blocks: bool = True) -> list[tuple[str, bytes]]:
    layout = get_layout(layout_id)
    lumps = [("DECORATE", DECORATE.encode("ascii"))]
    for side, name in enumerate(MAP_NAMES):
        text = textmap(build_map(layout, side, window_blocks=window_blocks))
        lumps += [(name, b""), ("TEXTMAP", text.encode("ascii")), ("ENDMAP", b"")]
    return lumps


def wad_bytes(layout_id: str, window_blocks: bool = True) -> bytes:
    return pack_wad(wad_lumps(layout_id, window_blocks=window_blocks))


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/igx/vizdoom`` (``~/.cache/igx/vizdoom``), or a temp dir if not writable."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    directory = base / "igx" / "vizdoom"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if os.access(directory, os.W_OK):
            return directory
    except OSError:
        pass
    directory = Path(tempfile.gettempdir()) / f"igx-vizdoom-{os.getuid()}"
    directory.mkdir(parents=True, exist_ok=True)
    return directory


def wad_path(layout_id: str, window_blocks: bool = True) -> Path:
    """The cached WAD of ``layout_id``, generated (atomically) if it is not there yet."""
    wad = wad_bytes(layout_id, window_blocks=window_blocks)
    suffix = "" if window_blocks else "-open-windows"
    path = cache_dir() / f"{layout_id}{suffix}-{hashlib.sha256(wad).hexdigest()[:16]}.wad"
    if not path.exists():
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        with os.fdopen(handle, "wb") as file:
            file.write(wad)
        os.replace(temporary, path)
    return path
