"""Who senses whom: the topology (undirected, or directed), and neighbours by sight."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from fleet.config.base import Strict


class Topology(Strict):
    kind: Literal["complete", "ring", "path", "star", "cycle", "edges"] = Field(
        "complete", description="named topology (cycle: directed, r1 senses r2, ..., rn senses r1, in the "
                                "robots' order: the cyclic-pursuit graph), or 'edges' for an explicit list"
    )
    edges: list[tuple[str, str]] | None = Field(None, max_length=249_500,  # every ordered pair of 500 robots
                                                description="edges by robot id (kind: edges): undirected pairs, "
                                                            "or with directed [from, to]: from senses to")
    directed: bool = Field(False, description="kind edges: each edge [from, to] says only that from senses to")

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data):
        if isinstance(data, str):
            return {"kind": data}
        if isinstance(data, dict):
            if "edges" in data and "kind" not in data:
                data = {**data, "kind": "edges"}
            edges = data.get("edges")
            if isinstance(edges, list):  # a before-validator hands on Python objects: strict wants tuples
                data = {**data, "edges": [tuple(e) if isinstance(e, list) else e for e in edges]}
        return data

    @model_validator(mode="after")
    def _edges_given(self):
        if self.kind == "edges" and not self.edges:
            raise ValueError("kind 'edges' needs a non-empty edges list")
        if self.kind != "edges" and self.edges is not None:
            raise ValueError(f"edges given with kind {self.kind!r}; use kind: edges")
        if self.directed and self.kind != "edges":
            raise ValueError(f"directed is for kind edges (kind {self.kind!r} has its own direction)")
        return self


class Sensing(Strict):
    """Neighbours by sight (paper Sec. IX's open question): at every tick robot i's neighbours
    are the robots of its topology that its camera sees (fleet.control.sensing): a directed,
    switching graph. The tracker then sends each robot, on robot/<id>/view, only what it sees."""

    range: float | None = Field(None, gt=0, le=1e4, description="proximity: see robots at most this far [m] "
                                                               "(none: any distance)")
    fov_deg: float = Field(360.0, gt=0, le=360.0, description="field of view centred on the heading [deg] "
                                                              "(360: all around)")
    occlusion: bool = Field(False, description="a robot hidden behind a nearer one (within its angular "
                                               "width, body_radius) is not seen")
    body_radius: float = Field(0.1, gt=0, le=10.0, description="a robot's radius for occlusion [m] (Scarab: ~0.1)")

    def fov(self) -> float:
        """The field of view [rad]."""
        return math.radians(self.fov_deg)

    def sense_range(self) -> float:
        return math.inf if self.range is None else self.range
