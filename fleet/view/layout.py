"""The Foxglove layout fleet ships (docs/foxglove/fleet-layout.json), built with foxglove-sdk's
layout API: the 3D panel from above following the fleet, the formation metrics, each robot's
omega, and the Log panel. It names only fleet's fixed viewer topics, so one layout serves every
run and any number of robots (omega is one series per array index)."""

from __future__ import annotations

import json

import foxglove.layouts as fl

from fleet.view.viewer import FLEET_FRAME, LOG, METRICS, SCENE

METRIC_SERIES = [  # (path under /metrics.metrics, label)
    ("R", "|p| (order parameter)"),
    ("radius", "circle radius R [m]"),
    ("target_radius", "target radius [m]"),
    ("centre_spread", "centre spread [m]"),
]


def build() -> fl.Layout:
    scene = fl.ThreeDeePanel(title="fleet from above", config=fl.ThreeDeeConfig(
        follow_tf=FLEET_FRAME, fixed_frame="world", follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=8.0, phi=0.0, theta_offset=0.0),
        topics={SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        layers={"grid": fl.BaseRendererGridLayerSettings(frame_id="world", size=20.0, divisions=20.0)},
    ))
    metrics = fl.PlotPanel(title="formation", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{METRICS}.metrics.{k}", label=label, enabled=True)
               for k, label in METRIC_SERIES],
        show_legend=True, legend_display="top", x_axis_val="timestamp", is_synced=True,
        min_y_value=0.0, y_axis_label="|p|, metres"))
    omega = fl.PlotPanel(title="omega of each robot [rad/s]", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{METRICS}.omega", label="omega", enabled=True, array_expansion="byIndex")],
        show_legend=True, legend_display="top", x_axis_val="timestamp", is_synced=True,
        y_axis_label="rad/s"))
    speed = fl.PlotPanel(title="v of each robot [m/s] (under the speed: braked by the safety filter)",
                         config=fl.PlotConfig(paths=[fl.PlotSeries(value=f"{METRICS}.v", label="v", enabled=True,
                                                                   array_expansion="byIndex")],
                                              show_legend=True, legend_display="top", x_axis_val="timestamp",
                                              is_synced=True, y_axis_label="m/s"))
    log = fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render=LOG, show_name=True, show_level=True))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=metrics), fl.SplitItem(proportion=2, content=omega),
        fl.SplitItem(proportion=2, content=speed), fl.SplitItem(proportion=1, content=log)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=scene), fl.SplitItem(proportion=2, content=right)]))


def layout_json() -> str:
    """The layout as the indented JSON file Foxglove imports."""
    return json.dumps(json.loads(build().to_json()), indent=2) + "\n"


# Lichtblick (and Foxglove Studio before 2.0) import a layout as LayoutData: every panel's
# config by id ("<type>!<id>"), a binary split tree of those ids, and the global variables,
# user scripts and playback settings. foxglove-sdk's {version, content} is not that.
LICHTBLICK_PANEL = {"ThreeDee": "3D", "Plot": "Plot", "Log": "RosOut"}


def lichtblick() -> dict:
    """The same layout as Lichtblick's LayoutData."""
    content = json.loads(build().to_json())["content"]
    config_by_id: dict[str, dict] = {}

    def node(c: dict):
        if c["type"] == "panel":
            kind = LICHTBLICK_PANEL.get(c["panelType"], c["panelType"])
            pid = f"{kind}!fleet{len(config_by_id) + 1}"
            config_by_id[pid] = {**c.get("config", {}), **({"title": c["title"]} if c.get("title") else {})}
            return pid
        return split(c["direction"], c["items"])

    def split(direction: str, items: list[dict]):
        if len(items) == 1:
            return node(items[0]["content"])
        first, rest = items[0], items[1:]
        total = first["proportion"] + sum(i["proportion"] for i in rest)
        return {"direction": direction, "first": node(first["content"]), "second": split(direction, rest),
                "splitPercentage": round(100.0 * first["proportion"] / total, 3)}

    tree = node(content)
    return {"configById": config_by_id, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": tree}


def lichtblick_json() -> str:
    return json.dumps(lichtblick(), indent=2) + "\n"
