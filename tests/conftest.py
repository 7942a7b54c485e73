import pytest

from fleet.config_io import parse_experiment


def experiment(**over):
    """A small valid experiment dict with overrides merged one level deep. Point robots
    (radius 0) unless a test gives them bodies: the paper's theorems are about points."""
    base = {
        "name": "t",
        "seed": 0,
        "duration_s": 10.0,
        "robots": {"count": 5, "radius": 0.0, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}},
        "topology": "complete",
        "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
    }
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            base[k] = {**base[k], **v}
        else:
            base[k] = v
    return base


@pytest.fixture
def make_exp():
    return lambda **over: parse_experiment(experiment(**over))


def docs_text() -> str:
    """The README and the guides (docs/guides/), whose examples the tests run as written."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    return "\n".join(p.read_text() for p in [root / "README.md", *sorted((root / "docs" / "guides").glob("*.md"))])


def pytest_collection_modifyitems(items):
    # the tests marked lasts(SECONDS) first, longest first: a worker that takes one of them late
    # runs it on alone while the other has finished (the workers take the tests in this order);
    # the rest keep their order. Only the second part's long tests are marked: they wait on
    # real time, not on the CPU, while the first part's long runs share the CPU with everything
    # beside them and come early in the collection anyway
    def lasts(item) -> float:
        m = item.get_closest_marker("lasts")
        return float(m.args[0]) if m is not None else 0.0

    items.sort(key=lambda item: -lasts(item))
