"""The worlds are one table by name (tracker_sim.worlds.WORLDS): exactly the kinds an
experiment may name, each a class with the worlds' common constructor."""

import importlib
import inspect
import typing

from fleet.config.world import World
from tracker_sim.worlds import WORLDS


def test_the_table_holds_exactly_the_kinds_the_config_takes_each_with_the_common_constructor():
    kinds = set(typing.get_args(World.model_fields["kind"].annotation))
    assert set(WORLDS) == kinds
    for module, name in WORLDS.values():
        try:
            cls = getattr(importlib.import_module(module), name)
        except ImportError:  # the ros2 world without the [ros2] extra: its module is still there
            continue
        assert list(inspect.signature(cls).parameters)[:3] == ["exp", "counts", "log"], cls
        assert isinstance(cls.live, bool)
