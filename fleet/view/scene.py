"""Foxglove well-known messages from plain numbers (pure: no I/O, no channels).

Frames: ``world`` is the arena (z up, metres); ``<id>`` is a robot's true pose and
``<id>/est`` the tracker's fused estimate of it. Headings are yaw about z.
"""

from __future__ import annotations

import math

import numpy as np

from foxglove.messages import (
    ArrowPrimitive, Color, FrameTransform, FrameTransforms, LinePrimitive, LinePrimitiveLineType, Log,
    LogLevel, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, TextPrimitive, Timestamp, Vector3,
)

WORLD = "world"
# Tableau-like palette: one colour per robot, cycled.
PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.4, 0.74),
           (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81)]
LEVELS = {"fault": LogLevel.Error, "warning": LogLevel.Warning}


def stamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def yaw(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def colour(i: int, alpha: float = 1.0) -> Color:
    r, g, b = PALETTE[i % len(PALETTE)]
    return Color(r=r, g=g, b=b, a=alpha)


def transforms(ns: int, truth: dict[str, tuple[float, float, float]],
               est: dict[str, tuple[float, float, float]], centroid: str | None = None) -> FrameTransforms:
    """world -> <id> from truth and world -> <id>/est from the fused pose; world -> centroid
    (unrotated) at the robots' mean position when a name is given."""
    ts = stamp(ns)
    extra = []
    if centroid is not None and truth:
        cx = sum(p[0] for p in truth.values()) / len(truth)
        cy = sum(p[1] for p in truth.values()) / len(truth)
        extra = [FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=centroid,
                                translation=Vector3(x=cx, y=cy, z=0.0), rotation=yaw(0.0))]
    out = [FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=rid,
                          translation=Vector3(x=x, y=y, z=0.0), rotation=yaw(th))
           for rid, (x, y, th) in truth.items()]
    out += [FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=f"{rid}/est",
                           translation=Vector3(x=x, y=y, z=0.0), rotation=yaw(th))
            for rid, (x, y, th) in est.items()]
    return FrameTransforms(transforms=out + extra)


def _arrow(c: Color, size: float) -> ArrowPrimitive:
    return ArrowPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=yaw(0.0)),
                          shaft_length=0.6 * size, shaft_diameter=0.25 * size,
                          head_length=0.4 * size, head_diameter=0.5 * size, color=c)


def robots(ns: int, ids: list[str], with_estimate: bool, size: float = 0.2) -> SceneUpdate:
    """Each robot as an arrow with its id, locked to its /tf frame (so it moves with /tf and
    need not be re-sent each frame), and its fused estimate as a faint arrow on ``<id>/est``."""
    ts = stamp(ns)
    entities = []
    for i, rid in enumerate(ids):
        text = TextPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.6 * size, z=0.05), orientation=yaw(0.0)),
                             billboard=True, font_size=14.0, scale_invariant=True,
                             color=Color(r=0.1, g=0.1, b=0.1, a=1.0), text=rid)
        entities.append(SceneEntity(timestamp=ts, frame_id=rid, id=f"robot/{rid}", frame_locked=True,
                                    arrows=[_arrow(colour(i), size)], texts=[text]))
        if with_estimate:
            entities.append(SceneEntity(timestamp=ts, frame_id=f"{rid}/est", id=f"estimate/{rid}",
                                        frame_locked=True, arrows=[_arrow(colour(i, 0.35), 0.8 * size)]))
    return SceneUpdate(entities=entities)


def touching(xy, radius: float, arena=None) -> list[bool]:
    """Which robots touch another (centres within 2 radius, to 1 um) or the arena's edge now."""
    p = np.asarray(xy, float).reshape(-1, 2)
    if radius <= 0 or not len(p):
        return [False] * len(p)
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    hit = np.any(d <= 2 * radius + 1e-6, axis=1)
    if arena is not None:
        x0, x1, y0, y1 = arena
        edge = np.minimum.reduce([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]])
        hit |= edge <= radius + 1e-6
    return hit.tolist()


def _loop(points, colour: Color, thickness: float = 1.0) -> LinePrimitive:
    return LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=thickness, scale_invariant=True,
                         points=points, color=colour)


def _disc(cx: float, cy: float, r: float, k: int = 36) -> list[Point3]:
    return [Point3(x=cx + r * math.cos(a), y=cy + r * math.sin(a), z=0.0) for a in (2 * math.pi * i / k for i in range(k))]


def bodies(ns: int, ids: list[str], radius: float, touch: list[bool], which=None) -> SceneUpdate:
    """Each robot's body (a circle of its radius, red while it touches), locked to the robot's
    /tf frame: it moves with /tf by itself, so it is sent when its colour changes (``which``:
    those robots' indices) and with the robots now and then, not every frame (36 points a
    robot a frame were the supervisor's largest cost at n = 50, docs/benchmarks.md)."""
    ts = stamp(ns)
    ring = _disc(0.0, 0.0, radius)
    return SceneUpdate(entities=[
        SceneEntity(timestamp=ts, frame_id=ids[i], id=f"body/{ids[i]}", frame_locked=True,
                    lines=[_loop(ring, RED if touch[i] else colour(i, 0.8), 2.0 if touch[i] else 1.0)])
        for i in (range(len(ids)) if which is None else which)])


RED = Color(r=0.9, g=0.1, b=0.1, a=1.0)


def shapes(ns: int, xy: list[tuple[float, float]], edges: list[int],
           circle: tuple[float, float, float] | None, arena=None) -> SceneUpdate:
    """The sensing graph's edges between the robots' true positions ``xy`` (``edges``: flat
    index pairs into xy), the target circle (cx, cy, R), if any, and the arena (the bodies
    follow their robots' frames: ``bodies``)."""
    ts = stamp(ns)
    pts = [Point3(x=x, y=y, z=0.0) for x, y in xy]
    entities = [SceneEntity(timestamp=ts, frame_id=WORLD, id="graph", lines=[LinePrimitive(
        type=LinePrimitiveLineType.LineList, thickness=1.5, scale_invariant=True, points=pts, indices=edges,
        color=Color(r=0.4, g=0.4, b=0.4, a=0.6))])]
    if circle is not None:
        cx, cy, r = circle
        ring = [Point3(x=cx + r * math.cos(a), y=cy + r * math.sin(a), z=0.0)
                for a in (2 * math.pi * k / 72 for k in range(72))]
        entities.append(SceneEntity(timestamp=ts, frame_id=WORLD, id="target", lines=[LinePrimitive(
            type=LinePrimitiveLineType.LineLoop, thickness=1.0, scale_invariant=True, points=ring,
            color=Color(r=0.2, g=0.6, b=0.2, a=0.8))]))
    if arena is not None:
        x0, x1, y0, y1 = arena
        corners = [Point3(x=x0, y=y0, z=0.0), Point3(x=x1, y=y0, z=0.0), Point3(x=x1, y=y1, z=0.0),
                   Point3(x=x0, y=y1, z=0.0)]
        entities.append(SceneEntity(timestamp=ts, frame_id=WORLD, id="arena",
                                    lines=[_loop(corners, Color(r=0.3, g=0.3, b=0.3, a=0.9), 2.0)]))
    return SceneUpdate(entities=entities)


def log(ns: int, name: str, kind: str, detail: str, counts: dict[str, int]) -> Log:
    """One fleet event as a Foxglove Log line; the name is the source the key proves."""
    text = kind if not detail else f"{kind}: {detail}"
    if counts:
        text += " " + " ".join(f"{k}={v}" for k, v in sorted(counts.items()))
    return Log(timestamp=stamp(ns), level=LEVELS.get(kind, LogLevel.Info), message=text, name=name)
