"""The viewer channels: the shipped Foxglove layout, what it plots exists in the files, and the
scene draws what the run has (robots, graph edges, the target circle)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from mcap.reader import make_reader

from fleet.analysis.recording import write_sim_result
from fleet.config_io import parse_experiment
from fleet.sim import simulate
from fleet.view.layout import METRIC_SERIES, layout_json
from tests.conftest import experiment
from tests.foxglove_decode import message_class

ROOT = Path(__file__).resolve().parents[2]


def panels(node):
    if node.get("type") == "panel":
        yield node
    for item in node.get("items", []):
        yield from panels(item["content"])


def test_shipped_layout_is_the_generated_one():
    assert (ROOT / "docs" / "foxglove" / "fleet-layout.json").read_text() == layout_json()
    kinds = sorted(p["panelType"] for p in panels(json.loads(layout_json())["content"]))
    assert kinds == ["Log", "Plot", "Plot", "Plot", "ThreeDee"]


@pytest.fixture(scope="module")
def sim_file(tmp_path_factory):
    exp = parse_experiment(experiment(duration_s=4.0, avoidance={"enabled": True, "kappa_p": 0.05, "d0": 1.0}))
    return exp, write_sim_result(simulate(exp), tmp_path_factory.mktemp("v") / "run.mcap")


def read(path, topic):
    with open(path, "rb") as f:
        for schema, _c, m in make_reader(f).iter_messages(topics=[topic]):
            yield schema, m


def test_every_plotted_path_is_in_the_file(sim_file):
    exp, path = sim_file
    msgs = [json.loads(m.data) for _s, m in read(path, "/metrics")]
    assert msgs and all(len(m["omega"]) == exp.robots.n == len(m["v"]) for m in msgs)
    assert all(m["ids"] == exp.robots.id_list() for m in msgs)
    for key, _label in METRIC_SERIES:
        assert all(isinstance(m["metrics"][key], float) for m in msgs), key
    # under avoidance the target is the closed-form radius, not v/omega0
    assert msgs[-1]["metrics"]["target_radius"] != pytest.approx(1.0, abs=1e-3)


def test_scene_draws_robots_edges_and_target_circle(sim_file):
    exp, path = sim_file
    cls = None
    robots, shapes = [], []
    for schema, m in read(path, "/scene"):
        cls = cls or message_class(schema.name, schema.data)
        u = cls.FromString(m.data)
        ids = {e.id for e in u.entities}
        (robots if any(i.startswith("robot/") for i in ids) else shapes).append(u)
    assert robots and shapes
    ents = {e.id: e for e in robots[0].entities}
    for rid in exp.robots.id_list():
        e = ents[f"robot/{rid}"]
        assert e.frame_id == rid and e.frame_locked and e.texts[0].text == rid and len(e.arrows) == 1
    last = {e.id: e for e in shapes[-1].entities}
    graph = last["graph"].lines[0]
    assert len(graph.indices) == 2 * len(exp.graph().edges) and len(graph.points) == exp.robots.n
    ring = last["target"].lines[0].points
    metrics = [json.loads(m.data) for _s, m in read(path, "/metrics")][-1]["metrics"]
    cx = sum(p.x for p in ring) / len(ring)
    cy = sum(p.y for p in ring) / len(ring)
    assert math.hypot(ring[0].x - cx, ring[0].y - cy) == pytest.approx(metrics["target_radius"], rel=1e-6)


def test_a_viewer_that_fails_never_stops_the_recording(tmp_path):
    from fleet.analysis.recording import RecordingWriter
    from fleet.analysis.reading import iter_messages
    from fleet.view.viewer import ViewSpec

    def broken(xy, theta):
        raise RuntimeError("a bug in a metric")

    w = RecordingWriter(tmp_path / "r.mcap", {"json": "{}", "version": "t"}, view=ViewSpec(("a",), (), broken, 1.0))
    for k in range(30):
        w.write("fleet/t/robot/a/truth", f'{{"ver":1,"t":{k / 10},"x":0.1,"y":0.2,"theta":0.3,"v":0.2,"omega":0.1}}'.encode())
    path = w.finish()
    assert w.viewer_errors > 0 and sum(1 for _ in iter_messages(path)) == 30


def test_with_sensing_the_scene_draws_who_sees_whom_at_each_frame(tmp_path):
    """A sensing run's /scene graph is the sensed graph of that frame's true poses, not the
    topology: the edges change as the robots turn."""
    import numpy as np

    from fleet.control.sensing import seen_by

    exp = parse_experiment(experiment(duration_s=20.0, sensing={"fov_deg": 90}))
    res = simulate(exp)
    path = write_sim_result(res, tmp_path / "s.mcap")
    cls, frames = None, []
    for schema, m in read(path, "/scene"):
        cls = cls or message_class(schema.name, schema.data)
        ents = {e.id: e for e in cls.FromString(m.data).entities}
        if "graph" in ents:
            line = ents["graph"].lines[0]
            xy = np.array([[p.x, p.y] for p in line.points])
            frames.append((xy, list(line.indices)))
    counts = {len(idx) // 2 for _xy, idx in frames}
    assert len(counts) > 1 and max(counts) < 2 * len(exp.graph().edges)  # switching, never the topology
    adj = exp.graph().adjacency()
    k = np.argmin(np.abs(res.t - 10.0))  # one frame checked against the sensing model at its time
    want = seen_by(exp.sensing, adj, res.xy[k], res.theta[k])
    match = [idx for xy, idx in frames if np.allclose(xy, res.xy[k], atol=1e-12)]
    assert match, "no frame at t = 10 s"
    got = np.zeros_like(adj)
    for i, j in zip(match[0][::2], match[0][1::2]):
        got[i, j] = 1
    assert np.array_equal(got, want)


def test_the_lichtblick_layout_is_layout_data_with_every_panel_of_the_foxglove_one():
    """Lichtblick's importer wants LayoutData (configById, globalVariables, playbackConfig; a
    split tree of panel ids), not foxglove-sdk's {version, content}."""
    import json
    from pathlib import Path

    from fleet.view.layout import build, lichtblick, lichtblick_json

    d = lichtblick()
    assert {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"} <= set(d)
    assert isinstance(d["globalVariables"], dict) and d["playbackConfig"]["speed"] == 1.0

    leaves = []

    def walk(n):
        if isinstance(n, str):
            leaves.append(n)
            return
        assert n["direction"] in ("row", "column") and 0 < n["splitPercentage"] < 100
        walk(n["first"])
        walk(n["second"])

    walk(d["layout"])
    assert sorted(leaves) == sorted(d["configById"])  # every leaf has a config, every config a place
    assert sorted(p.split("!")[0] for p in leaves) == ["3D", "Plot", "Plot", "Plot", "RosOut"]
    panels = json.loads(build().to_json())["content"]
    assert d["configById"][leaves[0]]["followTf"] == panels["items"][0]["content"]["config"]["followTf"]
    shipped = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "fleet-layout-lichtblick.json"
    assert shipped.read_text() == lichtblick_json()  # the shipped file is what fleet layout writes


def test_scene_draws_each_body_red_once_it_touches_and_metrics_carry_the_speeds(tmp_path):
    """Two robots head-on without the filter: their body circles (radius 0.15 m about each
    robot's own /tf frame, locked to it) turn red at the contact and stay red (both stopped
    there), each sent when its colour changes and once a second; /metrics has v."""
    exp = parse_experiment(experiment(duration_s=4.0, robots={"count": 2, "radius": 0.15, "random": None, "poses": [
        {"x": -0.5, "y": 0.0, "theta": 0.0}, {"x": 0.5, "y": 0.0, "theta": math.pi}]},
        law={"name": "circular-vision", "kappa": 1e-9, "omega0": 1e-9}, criterion={"kind": "none"},
        arena={"area": [-2.0, 2.0, -2.0, 2.0]}))
    path = write_sim_result(simulate(exp), tmp_path / "x.mcap")
    cls, frames, bodies = None, [], {"r1": [], "r2": []}
    for schema, m in read(path, "/scene"):
        cls = cls or message_class(schema.name, schema.data)
        ents = {e.id: e for e in cls.FromString(m.data).entities}
        if "graph" in ents:
            frames.append(ents)
        for rid in bodies:
            if f"body/{rid}" in ents:
                bodies[rid].append(ents[f"body/{rid}"])
    assert frames and all("arena" in f for f in frames)
    for rid, sent in bodies.items():
        red = [e.lines[0].color.r > 0.85 and e.lines[0].color.g < 0.2 for e in sent]
        assert red[0] is False and red[-1] is True and red.count(True) >= 1
        assert all(e.frame_id == rid and e.frame_locked for e in sent)
        ring = sent[0].lines[0].points  # about the robot's own frame's origin
        assert all(math.hypot(p.x, p.y) == pytest.approx(0.15, rel=1e-9) for p in ring)
        # at the start, at the contact and once a second of the 4 s: not in each of the ~40 frames
        assert 2 <= len(sent) <= 4 + 2 and len(frames) >= 35
    metrics = [json.loads(m.data) for _s, m in read(path, "/metrics")]
    assert metrics[0]["v"] == [0.2, 0.2] and metrics[-1]["v"] == [0.0, 0.0]
    assert metrics[-1]["metrics"]["touching"] == 2 and metrics[-1]["metrics"]["slowed"] == 2


def test_a_truth_payload_read_in_one_match_gives_what_the_field_by_field_reads_give():
    """The viewer reads pose, v and omega of a truth payload in one regex match of the compact
    form; every payload, compact or not, finite or not, must read as _pose and scan_number read it."""
    from fleet.view.scan import scan_number
    from fleet.view.viewer import _pose, _truth
    from fleet.wire.messages import Truth, encode

    compact = [encode(Truth(t=1.0, x=x, y=-0.25, theta=3.0, v=v, omega=om))
               for x, v, om in [(0.0, 0.2, 0.1), (-1e-7, 0.0, -0.0), (1e16, 5e-324, -2.5)]]
    other = [b'{"ver": 1, "t": 1.0, "x": 0.5, "y": 0.25, "theta": 1.0, "v": 0.1, "omega": 0.2}',  # spaced
             b'{"ver":1,"t":1.0,"x":1e999,"y":0.0,"theta":0.0,"v":0.1,"omega":NaN}',  # not finite
             b'{"ver":1,"t":1.0,"x":1-2,"y":0.0,"theta":0.0,"v":0.1,"omega":0.2}',  # not a number
             b'{"ver":1,"t":1.0,"omega":0.2,"v":0.1,"theta":0.0,"y":0.0,"x":3.0}', b"", b"{}"]
    for payload in compact + other:
        assert _truth(payload) == (_pose(payload), scan_number(payload, b'"v":'), scan_number(payload, b'"omega":'))
