"""The waypoint expert (the original's ``Waypointer``, docs/reference.md "Waypoint expert").

The expert knows the monster's side: it follows that side's vertex list (``layouts.py``). It only
needs the player's position and heading, so it is plain Python and is exercised without ViZDoom.

Procedure after every reset and every step:

1. the nearest listed waypoint v (Euclidean; ties go to the earlier list entry);
2. if the previous advice was USE and the action just taken was USE, v is marked pushed;
3. d = unit direction from the player to v's target, f = (cos heading, sin heading);
4. if d.f > 0.9 (about 25.8 degrees): USE if v asks for use and is not yet pushed, else FORWARD;
5. otherwise turn: TURN_LEFT if d_x f_y - f_x d_y < 0 (target counter-clockwise of the heading),
   else TURN_RIGHT.

The original's ``angle_tolerance`` argument was unused and is not reproduced; the 0.9 threshold is
what acted. A target exactly at the player's position (never the case on these maps) leaves d
undefined; the original's NaN comparisons then answered TURN_RIGHT, and so does this one.
"""

from __future__ import annotations

import math

from environments.vizdoom.game import FORWARD, TURN_LEFT, TURN_RIGHT, USE
from environments.vizdoom.geometry import Point, Waypoint

FACING_THRESHOLD = 0.9


class WaypointExpert:
    """The expert for one vertex list; ``reset()`` at every episode start clears the pushed flags."""

    def __init__(self, waypoints: tuple[Waypoint, ...]):
        by_name = {w.name: w for w in waypoints}
        self.waypoints = tuple(w for w in waypoints if w.listed)
        self.targets = tuple(by_name[w.target].position for w in self.waypoints)
        self.pushed = [False] * len(self.waypoints)
        self.last_advice: int | None = None

    def reset(self) -> None:
        self.pushed = [False] * len(self.waypoints)
        self.last_advice = None

    def nearest(self, position: Point) -> Waypoint:
        return self.waypoints[self.nearest_index(position)]

    def nearest_index(self, position: Point) -> int:
        x, y = position
        distances = [math.hypot(w.position[0] - x, w.position[1] - y) for w in self.waypoints]
        return distances.index(min(distances))  # the first of equal distances

    def advise(self, position: Point, angle: float, last_action: int | None) -> int:
        """The expert's action now; ``last_action`` is the action just taken (None after a reset)."""
        index = self.nearest_index(position)
        if self.last_advice == USE and last_action == USE:
            self.pushed[index] = True
        advice = self._action_toward(index, position, angle)
        self.last_advice = advice
        return advice

    def _action_toward(self, index: int, position: Point, angle: float) -> int:
        tx, ty = self.targets[index]
        dx, dy = tx - position[0], ty - position[1]
        norm = math.hypot(dx, dy)
        if norm == 0.0:
            return TURN_RIGHT
        dx, dy = dx / norm, dy / norm
        fx, fy = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        if dx * fx + dy * fy > FACING_THRESHOLD:
            waypoint = self.waypoints[index]
            return USE if waypoint.use and not self.pushed[index] else FORWARD
        return TURN_LEFT if dx * fy - fx * dy < 0 else TURN_RIGHT
