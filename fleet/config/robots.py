"""The robots: how many, their limits and bodies, and where they start (seeded)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from fleet.config.base import BODY_RADIUS, Angle, Coord, Strict
from fleet.control import placement
from fleet.errors import ConfigError
from fleet.wire.keys import ID_PATTERN, is_id


class PoseSpec(Strict):
    x: Coord = Field(description="initial x [m], world frame")
    y: Coord = Field(description="initial y [m], world frame")
    theta: Angle = Field(description="initial heading [rad], from the world x axis, counter-clockwise")


class RandomInit(Strict):
    area: tuple[Coord, Coord, Coord, Coord] = Field(
        (-1.5, 1.5, -1.5, 1.5), description="xmin, xmax, ymin, ymax [m] of the uniform draw"
    )
    min_separation: float = Field(0.4, ge=0.0, le=100.0, description="minimum distance between robots [m]")
    heading: tuple[Angle, Angle] = Field(
        (-math.pi, math.pi), description="range of the uniform heading draw [rad]"
    )

    @model_validator(mode="after")
    def _ordered(self):
        x0, x1, y0, y1 = self.area
        if not (x0 < x1 and y0 < y1):
            raise ValueError("area must be xmin < xmax, ymin < ymax")
        if not self.heading[0] <= self.heading[1]:
            raise ValueError("heading range must be (low, high) with low <= high")
        return self


class Robots(Strict):
    count: int | None = Field(None, ge=1, le=500, description="number of robots; ids become r1..rN")
    ids: list[str] | None = Field(None, max_length=500, description=f"explicit robot ids, {ID_PATTERN}")
    speed: float = Field(0.2, gt=0.0, le=10.0, description="forward speed v [m/s] (Scarab: 0.2)")
    omega_max: float = Field(1.5, gt=0.0, le=100.0, description="turn-rate limit [rad/s] (Scarab: 1.5)")
    radius: float = Field(BODY_RADIUS, ge=0.0, le=10.0,
                          description="body radius [m]: two robots touch when their centres are closer than "
                                      "twice it (Scarab, 20 x 22.2 cm: a bounding circle of 0.15 m; 0: points)")
    on_contact: Literal["stop", "pass"] = Field(
        "stop", description="what the plant does at a contact: stop (both robots stop where they touched, "
                            "for the rest of the run, as a crash would) or pass (through each other, the "
                            "paper's point robots; contacts are still counted)")
    poses: list[PoseSpec] | None = Field(None, description="explicit initial poses, one per robot")
    random: RandomInit | None = Field(None, description="seeded random initial poses (default if no poses)")

    @field_validator("ids")
    @classmethod
    def _ids(cls, ids):
        if ids is None:
            return ids
        for rid in ids:
            if not is_id(rid):
                raise ValueError(f"robot id {rid!r} must match {ID_PATTERN}")
        if len(set(ids)) != len(ids):
            raise ValueError("robot ids must be unique")
        return ids

    @model_validator(mode="after")
    def _consistent(self):
        if self.count is None and self.ids is None:
            raise ValueError("give robots.count or robots.ids")
        if self.count is not None and self.ids is not None and self.count != len(self.ids):
            raise ValueError(f"count {self.count} disagrees with {len(self.ids)} ids")
        if self.poses is not None and len(self.poses) != self.n:
            raise ValueError(f"{len(self.poses)} poses given for {self.n} robots")
        if self.poses is not None and self.random is not None:
            raise ValueError("give either poses or random, not both")
        if self.poses is None:
            rnd = self.random or RandomInit()
            if rnd.min_separation < 2 * self.radius:
                raise ValueError(f"random.min_separation {rnd.min_separation:g} m is less than 2 x radius "
                                 f"({2 * self.radius:g} m): robots could start inside each other")
            check_fits(rnd, self.n)
        else:
            overlap = placement.first_overlap([(p.x, p.y) for p in self.poses], 2 * self.radius)
            if overlap is not None:
                i, j, d = overlap
                raise ValueError(f"robots {self.id_list()[i]} and {self.id_list()[j]} start {d:.3f} m apart: "
                                 f"their bodies overlap (2 x radius = {2 * self.radius:g} m)")
        return self

    @property
    def n(self) -> int:
        return self.count if self.count is not None else len(self.ids)

    def id_list(self) -> list[str]:
        return list(self.ids) if self.ids is not None else [f"r{k + 1}" for k in range(self.n)]


def check_fits(rnd: "RandomInit", n: int) -> None:
    s = rnd.min_separation
    if n <= 1 or s == 0:
        return
    fits = placement.capacity(rnd.area, s)
    if n > fits:
        raise ValueError(f"random: {n} robots {s:g} m apart do not fit in area {list(rnd.area)} "
                         f"(random placement fits about {int(fits)}); enlarge the area")


def draw_poses(rnd: RandomInit, n: int, seed: int) -> list[PoseSpec]:
    """Seeded uniform poses in the area with a minimum separation (fleet.control.placement)."""
    drawn = placement.draw(rnd.area, rnd.min_separation, rnd.heading, n, seed)
    if drawn is None:
        raise ConfigError(f"robots.random: cannot place {n} robots {rnd.min_separation} m apart in {rnd.area}")
    pts, headings = drawn
    return [PoseSpec(x=float(p[0]), y=float(p[1]), theta=float(h)) for p, h in zip(pts, headings)]
