"""Scripted reference policies on the engine's readings (for tests and sanity baselines).

``RoutePolicy(env_id, side)`` follows the waypoint expert of a *fixed* side whatever the monster's
actual side: with ``side=EAST_ROUTE_SIDE`` (0, the original's map "a") it always takes the east
route (Monster Room 1: through the east door to the east switch; Monster Room 2: through the
two-door room's east door to the east switch). It therefore exits when the monster is on the
other side and opens the monster's door when it is not, dying about half the time.
"""

from __future__ import annotations

from environments.vizdoom import resolve_vizdoom_id
from environments.vizdoom.expert import WaypointExpert
from environments.vizdoom.game import Reading
from environments.vizdoom.layouts import EAST_ROUTE_SIDE, get_layout


class RoutePolicy:
    """The expert of one fixed side; call ``reset()`` at each episode start, then ``act`` per step."""

    def __init__(self, env_id: str, side: int = EAST_ROUTE_SIDE):
        self.expert = WaypointExpert(get_layout(resolve_vizdoom_id(env_id)).waypoints[side])
        self.last_action: int | None = None

    def reset(self) -> None:
        self.expert.reset()
        self.last_action = None

    def act(self, reading: Reading) -> int:
        self.last_action = self.expert.advise(reading.position, reading.angle, self.last_action)
        return self.last_action
