"""The tracker emulator's camera, odometry and clock, the agents' estimator, what is
recorded and plotted."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from fleet.config.base import Strict


class Camera(Strict):
    rate_hz: float = Field(30.0, gt=0, le=1000.0, description="overhead camera fix rate [Hz]")
    sigma_xy: float = Field(0.02, ge=0, description="position noise sigma [m] (paper: 2 cm)")
    sigma_theta_deg: float = Field(5.0, ge=0, description="heading noise sigma [deg] (paper: 5 deg)")
    dropout: float = Field(0.05, ge=0, le=1, description="probability a fix is lost")
    outlier: float = Field(0.0, ge=0, le=1, description="probability a fix is a gross outlier (0.5 m off)")
    latency_s: float = Field(0.0, ge=0, le=5.0, description="delay of a fix [s]")
    # what real overhead trackers add to white noise, on by default and calibrated to a fused
    # error of ~2 cm and ~2 deg RMS (white alone, the paper's stated noise: ~0.35 cm, ~0.5 deg;
    # configs/paper/ set these to 0 to run the tracker the paper states)
    bias_xy: float = Field(0.01, ge=0, le=1.0, description="per-robot constant offset, sigma per axis [m] "
                                                          "(marker placement, lens calibration)")
    bias_theta_deg: float = Field(2.0, ge=0, le=90.0, description="per-robot constant heading offset, sigma [deg]")
    correlated_xy: float = Field(0.015, ge=0, le=1.0, description="time-correlated (first-order Gauss-Markov) "
                                                                 "position error, stationary sigma [m]")
    correlated_theta_deg: float = Field(4.0, ge=0, le=90.0, description="Gauss-Markov heading error, sigma [deg]")
    correlation_s: float = Field(1.0, gt=0, le=600.0, description="correlation time of that error [s]")
    lost_rate_hz: float = Field(0.02, ge=0, le=10.0, description="rate of lost tracks per robot (no fix at all) [1/s]")
    lost_s: float = Field(1.5, ge=1.0, le=60.0, description="mean length of a lost track, at least 1 s [s]")


class Odometry(Strict):
    wheel_base: float = Field(0.21, gt=0, description="differential-drive wheel base [m] (Scarab: 0.21)")
    sigma_wheel: float = Field(0.01, ge=0, description="wheel speed noise sigma [m/s] per wheel")
    slip_rate_hz: float = Field(0.05, ge=0, le=10.0, description="rate of wheel slip events per robot [1/s]")
    slip_s: float = Field(0.5, gt=0, le=10.0, description="length of a slip event [s]")
    slip_fraction: float = Field(0.3, ge=0, le=1.0, description="during a slip one wheel's measured speed is off "
                                                              "by up to this fraction")


class Noise(Strict):
    enabled: bool = Field(True, description="false: the tracker publishes ground truth as the fused pose")
    camera: Camera = Camera()
    odometry: Odometry = Odometry()


class Clock(Strict):
    mode: Literal["lockstep", "realtime"] = Field("lockstep", description="lockstep: deterministic; realtime: wall clock")
    time_scale: float = Field(1.0, ge=0.01, le=1000.0, description="realtime: sim seconds per wall second")
    tick_timeout_s: float = Field(2.0, gt=0, le=600.0,
                                  description="lockstep: wall time to wait for each robot's command [s]")
    rejoin_s: float = Field(10.0, ge=0, le=600.0,
                            description="lockstep: wall time a robot whose liveliness went away mid-run (its relay "
                                        "router restarting, its link flapping) has to come back before the run "
                                        "steps without it; the tick is then published again for it [s]")
    max_lag_s: float = Field(1.0, gt=0, le=3600.0,
                             description="realtime: a run whose tracker falls this far behind its wall-clock "
                                         "schedule fails (it is then not running in real time) [s]")
    max_missed_frac: float = Field(0.02, ge=0.0, le=1.0,
                                   description="realtime: a run fails when more than this fraction of its robot-ticks "
                                               "had no answer to the previous tick by the tick (the robot was steered "
                                               "by an older command); 0.02 allows a one-tick hiccup every 2.5 s at "
                                               "20 Hz, and a lost link fails the run")


VIEW_ABOVE_DEGREE = 8  # transport auto: views when robots have more neighbours than this on average


class Tracker(Strict):
    pose_hz: float = Field(20.0, gt=0, le=1000.0, description="rate of pose/position publication and control ticks [Hz]")
    physics_substeps: int = Field(5, ge=1, le=100, description="plant integration steps per pose tick")
    watchdog_s: float = Field(0.5, gt=0, le=60.0,
                              description="stop a robot whose command is older than this (sim time) [s]")
    transport: Literal["auto", "keys", "view"] = Field(
        "auto", description="auto: view with sensing or safety, or when a robot has more than 8 neighbours on "
                            "average (bench/transport.py), keys otherwise; keys: each robot's pose and position on "
                            "their own keys (each agent subscribes to its "
                            "pose and one position key per neighbour); view: one message per robot per tick on "
                            "robot/<id>/view with its pose and its neighbours' positions (one subscription per "
                            "agent: cheaper on large graphs)")


class Agent(Strict):
    stale_s: float = Field(0.5, gt=0, description="drop a neighbour whose newest position is older than this [s]")
    derivative_window_s: float = Field(
        0.5, gt=0, description="least-squares window of the flow/loom estimator [s]; velocity lag = half of it")


class Plots(Strict):
    at: list[float] | None = Field(
        None, max_length=12, description="fleet analyze: the moments of the snapshot panels [s] (default: four "
                                         "spread over the run), e.g. the paper's figure times; those "
                                         "after the recording's end are left out")

    @field_validator("at")
    @classmethod
    def _at(cls, v):
        if v is not None and (not v or any(t < 0 for t in v)):
            raise ValueError("plots.at: one or more times >= 0 [s]")
        return v


class Record(Strict):
    truth_hz: float = Field(10.0, gt=0, le=1000.0, description="fleet sim: truth channel rate [Hz]")
