"""One ViZDoom engine running a Monster Room WAD: configuration, episode start, stepping, reading.

This is the only module that imports ``vizdoom`` (lazily, inside ``DoomRoom.__init__``), so the rest
of ``environments.vizdoom`` loads without it.

Configuration: the original's cfg (docs/reference.md "ViZDoom engine settings"): 320x240 RGB24
(the original's gym wrapper forced RGB), HUD and weapon rendered, no crosshair, decals or
particles, no sound, hidden window, synchronous PLAYER mode, skill 5, episode start after 14 tics,
buttons MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, USE (actions 0..3), each action held for 8 tics.
Departures: the engine has no timeout (igx counts the 72 agent steps itself, so a step limit never
races the engine: docs/decisions.md "An exit at any step pays +2"), and the engine's living reward
and death penalty are not set (igx computes every reward; the original used them only to detect
death).

The engine writes its ``_vizdoom.ini`` and an empty ``_vizdoom/`` folder next to the cached WADs
instead of into the working directory: the config path is set, and the engine process is started
with the cache folder as its working directory (this process changes directory for the duration of
``init()`` only, about 0.2 s).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from environments.vizdoom.wad import MAP_NAMES

FRAME_SKIP = 8
EPISODE_START_TICS = 14
SKILL = 5
SCREEN_HEIGHT, SCREEN_WIDTH = 240, 320
NUM_ACTIONS = 4
FORWARD, TURN_LEFT, TURN_RIGHT, USE = range(NUM_ACTIONS)
_ONE_HOT = [[float(i == a) for i in range(NUM_ACTIONS)] for a in range(NUM_ACTIONS)]
IDLE = [0.0] * NUM_ACTIONS  # no button pressed (not an agent action; tests stand still with it)


@dataclass(frozen=True)
class Reading:
    """What the engine says after an episode start or a step."""

    x: float
    y: float
    angle: float  # degrees, 0 east, counter-clockwise
    health: float
    finished: bool  # the engine ended the episode (death or exit: the engine has no timeout)
    dead: bool
    screen: np.ndarray | None  # (240, 320, 3) uint8 RGB; None once the episode has finished

    @property
    def position(self) -> tuple[float, float]:
        return (self.x, self.y)


class DoomRoom:
    """A ``vizdoom.DoomGame`` on one WAD. ``engine_core`` pins the engine process to that CPU core.

    Pinning (docs/reference.md "Running ViZDoom headless and fast"): the engine is a child
    process taking turns with Python over IPC, and a step is fastest when both run on one core. The engine inherits the
    affinity at ``init()``; this process's own affinity is set to ``{engine_core}`` for the call
    and restored afterwards, so only the engine stays pinned unless the caller pins itself too.
    """

    def __init__(self, wad: str | Path, engine_core: int | None = None):
        import vizdoom as vzd

        self._vzd = vzd
        self.game = game = vzd.DoomGame()
        game.set_doom_scenario_path(str(wad))
        self.map_name = MAP_NAMES[0]  # the map loaded now
        game.set_doom_map(self.map_name.lower())
        game.set_doom_config_path(str(Path(wad).parent / "_vizdoom.ini"))
        game.set_screen_resolution(vzd.ScreenResolution.RES_320X240)
        game.set_screen_format(vzd.ScreenFormat.RGB24)
        game.set_window_visible(False)
        game.set_sound_enabled(False)
        game.set_render_hud(True)
        game.set_render_crosshair(False)
        game.set_render_weapon(True)
        game.set_render_decals(False)
        game.set_render_particles(False)
        game.set_mode(vzd.Mode.PLAYER)
        game.set_doom_skill(SKILL)
        game.set_episode_start_time(EPISODE_START_TICS)
        game.set_episode_timeout(0)
        game.set_available_buttons([vzd.Button.MOVE_FORWARD, vzd.Button.TURN_LEFT, vzd.Button.TURN_RIGHT,
                                    vzd.Button.USE])
        game.set_available_game_variables([vzd.GameVariable.POSITION_X, vzd.GameVariable.POSITION_Y,
                                           vzd.GameVariable.ANGLE, vzd.GameVariable.HEALTH])
        _init_engine(game, Path(wad).parent, engine_core)

    def start(self, side: int, engine_seed: int) -> Reading:
        """A new episode on the map of ``side``, the engine's episode RNG seeded with ``engine_seed``.

        ``set_doom_map`` loads a map at once (about 2 ms on top of ``new_episode``'s 2 ms), so it is
        called only when the side's map is not the one loaded; episodes are the same either way.
        """
        if MAP_NAMES[side] != self.map_name:
            self.map_name = MAP_NAMES[side]
            self.game.set_doom_map(self.map_name.lower())
        self.game.set_seed(int(engine_seed))
        self.game.new_episode()
        return self.read()

    def act(self, action: int | list[float]) -> Reading:
        """Hold one action's button (or an explicit button list) for ``FRAME_SKIP`` tics."""
        buttons = _ONE_HOT[action] if isinstance(action, (int, np.integer)) else action
        self.game.make_action(buttons, FRAME_SKIP)
        return self.read()

    def read(self) -> Reading:
        game, variables = self.game, self._vzd.GameVariable
        finished = game.is_episode_finished()
        state = None if finished else game.get_state()
        return Reading(
            x=game.get_game_variable(variables.POSITION_X),
            y=game.get_game_variable(variables.POSITION_Y),
            angle=game.get_game_variable(variables.ANGLE),
            health=game.get_game_variable(variables.HEALTH),
            finished=finished,
            dead=game.is_player_dead(),
            screen=None if state is None else state.screen_buffer,
        )

    def close(self) -> None:
        self.game.close()


def _init_engine(game, workdir: Path, engine_core: int | None) -> None:
    """Start the engine process in ``workdir``, pinned to ``engine_core`` if given (see ``DoomRoom``)."""
    previous_dir, previous_affinity = os.getcwd(), os.sched_getaffinity(0)
    os.chdir(workdir)
    try:
        if engine_core is not None:
            os.sched_setaffinity(0, {engine_core})
        game.init()
    finally:
        os.chdir(previous_dir)
        if engine_core is not None:
            os.sched_setaffinity(0, previous_affinity)
