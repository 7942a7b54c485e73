"""The formation a run must reach and hold, and how closely (fleet.analysis.tolerances)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from fleet.config.base import Strict


class Criterion(Strict):
    kind: Literal["auto", "circle", "parallel", "none"] = Field(
        "auto", description="formation to check; auto: circle for circular laws, parallel for parallel laws, "
                            "none for a custom law"
    )
    radius: float | Literal["any"] | None = Field(
        None, description="circle: the robots' positions on one circle about their mean, equally spaced, of this "
                          "radius [m] (any: whatever its radius); for a law without omega0. none: the built-in "
                          "circular laws' circle of centres, radius speed / |omega0|")
    center_tol: float | None = Field(None, gt=0, description="circle: max distance of any centre c_i from their "
                                                            "mean [m]; none: max(5 cm, noise_factor x the fused "
                                                            "centre error) (fleet.analysis.tolerances)")
    radius_tol: float | None = Field(None, gt=0, description="circle: max |distance to centre - v/omega0| [m]; "
                                                            "none: as center_tol")
    spacing_tol_deg: float | None = Field(None, gt=0, description="circle: max deviation of phase gaps from 360/n "
                                                                 "[deg]; none: max(5 deg, noise_factor x sqrt 2 x "
                                                                 "the fused centre error / radius)")
    heading_tol_deg: float | None = Field(None, gt=0, description="parallel: max heading deviation from the mean "
                                                                 "[deg]; none: max(2 deg, noise_factor x the fused "
                                                                 "heading error)")
    noise_factor: float = Field(3.0, ge=0, le=100.0, description="unset tolerances are this many times the fused "
                                                                 "pose error the robots steer on (the configured "
                                                                 "tracker's; 0 in fleet sim), never below the "
                                                                 "paper's; 0: always the paper's")
    stop_on_pass: bool = Field(False, description="fleet run: stop once the criterion has held for hold_s; the run "
                                                  "(fleet sim's too) is then judged on the first hold_s it held, not "
                                                  "on holding to the end")
    hold_s: float = Field(5.0, ge=0, description="how long the criterion must hold to count as reached [s]")
    allow_contact: bool = Field(False, description="true: a run whose robots touched (or left the arena) may "
                                                   "still pass, for studying the bare laws; contacts are "
                                                   "reported either way")
