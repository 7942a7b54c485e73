"""What every section of an experiment shares: strict models and the bounds of a run."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field


MAX_CONFIG_BYTES = 1 << 20
MAX_TICKS = 10_000_000  # duration x rate bound of one run (fleet sim steps, tracker ticks)


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


BODY_RADIUS = 0.15  # [m]: the paper's Scarab (20 x 22.2 cm), like the speed and turn-rate defaults
MAX_COORD = 1e4  # [m]: a lab's floor many times over; far beyond, positions and their products overflow
MAX_ANGLE = 1e3  # [rad]: any heading, wrapped many times; beyond, sin/cos lose every digit
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]
