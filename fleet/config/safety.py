"""The arena and the barrier filter (fleet.control.safety; docs/safety.md)."""

from __future__ import annotations

from pydantic import Field, model_validator

from fleet.config.base import Coord, Strict
from fleet.errors import ConfigError


class Arena(Strict):
    """The tracked area, a rectangle: a robot whose body crosses its edge has a contact with
    the arena; the safety filter keeps every robot inside."""

    area: tuple[Coord, Coord, Coord, Coord] = Field(description="xmin, xmax, ymin, ymax [m]")

    @model_validator(mode="after")
    def _ordered(self):
        x0, x1, y0, y1 = self.area
        if not (x0 < x1 and y0 < y1):
            raise ValueError("area must be xmin < xmax, ymin < ymax")
        return self


class Safety(Strict):
    """A control barrier function filter on every robot (fleet.control.safety): each agent
    limits its own speed so that, with every robot near it doing its share, no two bodies come
    closer than 2 radius + margin (and none leaves the arena). docs/design.md, Safety."""

    enabled: bool = Field(False, description="filter every command (off: the paper's bare laws)")
    range: float = Field(1.0, gt=0, le=100.0, description="proximity sensor: each robot is told the positions "
                                                          "of the robots within this distance [m]")
    margin: float = Field(0.08, ge=0, le=10.0,
                          description="distance kept beyond the bodies [m]: the error of two fused positions "
                                      "(default tracker: 3.0 cm RMS, 7.8 cm at the 99.9th percentile; "
                                      "docs/safety.md)")
    gain: float = Field(5.0, gt=0, le=1000.0, description="barrier decay rate gamma [1/s]: the distance to the "
                                                          "safe set may shrink by at most 1 - exp(-gamma dt) "
                                                          "of itself per tick")
    heading_error_deg: float = Field(10.0, ge=0, le=45.0, description="error of the own fused heading the "
                                                                      "filter allows for [deg] (default tracker: "
                                                                      "1.9 deg RMS, 9.2 at the 99.9th percentile)")
    latency_s: float | None = Field(None, ge=0, le=5.0, description="command latency the margin covers [s] "
                                                                     "(none: 0 in lockstep, one tick in realtime)")
    steer: bool = Field(True, description="true: the filter chooses v and omega together and turns a robot away "
                                          "from the robots ahead of it; false: it limits v only (omega the law's), "
                                          "which brakes dense fleets into a standstill (docs/safety.md)")
    lookahead: float = Field(0.5, gt=0, le=10.0, description="steer: a turn is judged by the speed the barrier "
                                                             "would allow along the heading it reaches this long "
                                                             "ahead, so that turning away buys speed [s]")
    deadlock_s: float = Field(2.0, gt=0, le=600.0, description="a robot that stands (under 10 % of its speed) "
                                                               "this long while its law wants it to move is in "
                                                               "deadlock, and heads for the open side [s]")
    orbit: float | None = Field(None, ge=-1e4, le=1e4,
                                description="steer: the radius [m] of the circle the law keeps each robot on, "
                                            "signed as its turn (+ counter-clockwise; 0: none), by which a turn is "
                                            "priced; none: speed / omega0 for the built-in circular laws, 0 for the "
                                            "others (a custom law that circles gives its own)")
    resolve_deadlocks: bool = Field(True, description="a robot in deadlock heads for the open side (through the "
                                                      "filter, so no closer to anyone than it allows); false: "
                                                      "deadlocks are only reported")


def check_arena(arena: Arena, radius: float, ids, poses) -> None:
    """Every body inside the arena at the start (ConfigError naming the first that is not)."""
    x0, x1, y0, y1 = arena.area
    for rid, p in zip(ids, poses):
        if not (x0 + radius <= p.x <= x1 - radius and y0 + radius <= p.y <= y1 - radius):
            raise ConfigError(f"robot {rid} starts at ({p.x:.3f}, {p.y:.3f}), its body outside arena.area "
                              f"{list(arena.area)}")
