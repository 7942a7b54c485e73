"""Hypothesis properties: config round trip, law invariances, saturation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.config import resolve
from fleet.config_io import config_metadata, experiment_from_metadata, parse_experiment
from fleet.control import laws
from fleet.control.measurements import all_pairs
from fleet.control.graph import make_graph
from fleet.wire.messages import Cmd, decode, encode

finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(3, 8), seed=st.integers(0, 10_000), kind=st.sampled_from(["complete", "ring", "path", "star"]),
       kappa=st.floats(0.01, 1.0), omega0=st.floats(0.05, 1.0), avoid=st.booleans())
def test_config_round_trips_through_metadata(n, seed, kind, kappa, omega0, avoid):
    exp = parse_experiment({
        "name": "p", "seed": seed, "robots": {"count": n, "radius": 0.0, "random": {"area": [-3, 3, -3, 3], "min_separation": 0.2}},
        "topology": kind, "law": {"name": "circular-vision", "kappa": kappa, "omega0": omega0},
        "avoidance": {"enabled": avoid},
    })
    assert experiment_from_metadata(config_metadata(exp)) == resolve(exp)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 10_000), ang=st.floats(-math.pi, math.pi), dx=finite, dy=finite)
def test_vision_laws_invariant_under_rigid_motion(seed, ang, dx, dy):
    rng = np.random.default_rng(seed)
    n = 5
    xy = rng.uniform(-2, 2, (n, 2))
    th = rng.uniform(-math.pi, math.pi, n)
    om = rng.uniform(-1, 1, n)
    adj = make_graph("complete", n).adjacency()
    c, s = math.cos(ang), math.sin(ang)
    xy2 = xy @ np.array([[c, -s], [s, c]]).T + [dx, dy]
    a, b = all_pairs(xy, th, 0.2, om), all_pairs(xy2, th + ang, 0.2, om)
    np.testing.assert_allclose(laws.circular_vision(a.bearing, adj, 0.1, 0.2), laws.circular_vision(b.bearing, adj, 0.1, 0.2), atol=1e-8)
    np.testing.assert_allclose(laws.parallel_vision(a.bearing, a.flow, a.loom, adj, -1, om),
                               laws.parallel_vision(b.bearing, b.flow, b.loom, adj, -1, om), atol=1e-8)
    np.testing.assert_allclose(laws.avoidance(a.bearing, a.range, adj, 0.1, 0.5), laws.avoidance(b.bearing, b.range, adj, 0.1, 0.5), atol=1e-8)


@given(v=st.floats(allow_nan=False), om=st.floats(allow_nan=False), vmax=st.floats(0.01, 10), wmax=st.floats(0.01, 10))
def test_saturation_stays_within_limits(v, om, vmax, wmax):
    sv, so = laws.saturate(v, om, vmax, wmax)
    assert 0 <= sv <= vmax and -wmax <= so <= wmax


@given(t=finite, seq=st.integers(0, 2**40), v=finite, om=finite)
def test_cmd_round_trip(t, seq, v, om):
    m = Cmd(t=t, seq=seq, v=v, omega=om)
    assert decode(Cmd, encode(m)) == m


_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
_seen = st.builds(lambda i, x, y: (f"r{i}", x, y), st.integers(0, 999), _finite, _finite)


# every kind of float the serializer spells differently: subnormals, exponents both ways, -0.0
_spelled = st.one_of(_finite, st.sampled_from([0.0, -0.0, 1e-5, 1e-7, 1e15, 1e16, 5e-324, 1.7976931348623157e308]))


@settings(max_examples=300, deadline=None)
@given(seq=st.integers(0, 10**12), t=_spelled, pose=st.tuples(_spelled, _spelled, _spelled),
       cov=st.lists(_spelled, min_size=9, max_size=9), truth=st.lists(_spelled, min_size=5, max_size=5),
       seen=st.lists(_seen, max_size=12), near=st.lists(_seen, max_size=5))
def test_a_batch_encoded_tick_is_byte_identical_to_the_models_encoding(seq, t, pose, cov, truth, seen, near):
    """The tracker encodes each tick's floats in one serializer call and splices the payloads
    (fleet.wire.batch): every payload must be exactly what encode(Model(...)) makes, so the
    recording, the replay of a tick and lockstep determinism cannot tell the two apart."""
    from fleet.wire import batch
    from fleet.wire.messages import Pose, Position, Seen, Truth, View, decode

    flat = [t, *pose, *cov, *truth] + [f for _, x, y in seen + near for f in (x, y)]
    tok = batch.floats(flat)
    tb, sb, xyth, cv, tr, rest = tok[0], b"%d" % seq, tok[1:4], tok[4:13], tok[13:18], tok[18:]
    entries = [batch.seen_entry(batch.seen_head(i), rest[2 * k], rest[2 * k + 1]) for k, (i, _, _) in enumerate(seen + near)]
    as_seen = [Seen(id=i, x=x, y=y) for i, x, y in seen]
    as_near = [Seen(id=i, x=x, y=y) for i, x, y in near]
    view = encode(View(seq=seq, t=t, x=pose[0], y=pose[1], theta=pose[2], cov=cov, seen=as_seen, near=as_near))
    spliced = batch.view(sb, tb, xyth, cv, entries[:len(seen)], entries[len(seen):])
    assert spliced == view
    assert decode(View, spliced, 1 << 20) == decode(View, view, 1 << 20)
    assert batch.pose(sb, tb, xyth, cv) == encode(Pose(seq=seq, t=t, x=pose[0], y=pose[1], theta=pose[2], cov=cov))
    assert batch.position(sb, tb, xyth[0], xyth[1]) == encode(Position(seq=seq, t=t, x=pose[0], y=pose[1]))
    assert batch.truth(tb, tr) == encode(Truth(t=t, x=truth[0], y=truth[1], theta=truth[2], v=truth[3], omega=truth[4]))


@given(good=st.lists(_finite, max_size=20), bad=st.sampled_from([math.nan, math.inf, -math.inf]), at=st.integers(0, 20))
def test_a_batch_with_a_non_finite_float_is_refused_as_the_models_refuse_it(good, bad, at):
    from fleet.wire import batch

    with pytest.raises(ValueError):
        batch.floats(good[:at] + [bad] + good[at:])
