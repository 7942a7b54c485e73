"""A custom law's agent CPU a tick against the built-in law, in real fleet runs.

    python -m bench.custom_law [--sizes 5 50] [--ticks 401] [--repeat 3]

Each row is bench.perf's run shape (lockstep, complete graph, noise on, point robots,
transport auto, 20 Hz) with law (19) twice: the built-in ``circular-vision`` and the same law
as a custom law (configs/custom/circle19.py: numpy on the agent's (k,) arrays, called through
fleet.control.custom). Every process's CPU is sampled from "all alive" to the summary
(bench.roles.sample); the figure is each agent's CPU milliseconds a tick, the median of
--repeat runs, the two laws interleaved so the machine's weather falls on both. Beside it, the
decision alone in this process (agents.policy: decide against decide_custom on the same
measurements), microseconds a call.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np

from bench.common import config
from bench.roles import sample
from bench.run import table

ROOT = Path(__file__).resolve().parents[1]
LAW19 = ROOT / "configs" / "custom" / "circle19.py"


def custom_config(n: int, ticks: int) -> dict:
    cfg = config(n, "complete", "lockstep", 20.0, True, ticks=ticks, transport="auto")
    cfg["name"] = f"perf-custom-{n}"
    cfg["law"] = {"name": "custom", "function": "circle19:omega", "params": {"kappa": 0.05, "omega0": 0.2},
                  "file": str(LAW19)}
    return cfg


def agent_ms(cfg: dict) -> float:
    got = sample(cfg)
    agents = [c for k, c in got.used.items() if k.startswith("agent-")]
    return 1e3 * sum(agents) / len(agents) / got.ticks


def decide_us(k: int, calls: int = 20000) -> tuple[float, float]:
    """(built-in, custom) microseconds a decision on k neighbours, in this process."""
    from agents.policy import decide, decide_custom
    from fleet.config import resolve
    from fleet.config_io import parse_experiment, locate_law
    from fleet.control import custom
    from fleet.wire.messages import agent_config_for

    n = k + 1
    built = resolve(parse_experiment(config(n, "complete", "lockstep", 20.0, True)))
    own = resolve(locate_law(parse_experiment(custom_config(n, 401)), LAW19.parent))
    rng = np.random.default_rng(0)
    meas = [(f"r{j}", float(r), float(b), math.nan, math.nan)
            for j, (r, b) in enumerate(zip(rng.uniform(0.3, 3, k), rng.uniform(-math.pi, math.pi, k)))]
    cb, co = agent_config_for(built, "x", "r1"), agent_config_for(own, "x", "r1")
    fn = custom.load(own.law)
    out = []
    for call in (lambda: decide(cb, meas, 0.0), lambda: decide_custom(co, fn, meas, 0.0, 1.0)):
        t0 = time.perf_counter()
        for _ in range(calls):
            call()
        out.append(1e6 * (time.perf_counter() - t0) / calls)
    return out[0], out[1]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m bench.custom_law", description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[5, 50])
    p.add_argument("--ticks", type=int, default=401)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    print(f"{platform.node()}: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    rows = []
    for n in a.sizes:
        runs = {"built-in": [], "custom": []}
        for _ in range(a.repeat):  # interleaved: the host's weather falls on both
            runs["built-in"].append(agent_ms(config(n, "complete", "lockstep", 20.0, True, ticks=a.ticks,
                                                    transport="auto")))
            runs["custom"].append(agent_ms(custom_config(n, a.ticks)))
        b, c = (float(np.median(runs[k])) for k in ("built-in", "custom"))
        db, dc = decide_us(n - 1)
        rows.append((n, f"{b:.3f}", f"{c:.3f}", f"{c / b:.2f}x", f"{db:.1f}", f"{dc:.1f}",
                     " ".join(f"{x:.3f}" for x in runs["built-in"]), " ".join(f"{x:.3f}" for x in runs["custom"])))
    table(f"agent CPU a tick, law (19) built in and as a custom law (lockstep, complete graph, noise on, "
          f"{a.ticks} ticks, median of {a.repeat})",
          ["n", "built-in ms", "custom ms", "custom/built-in", "decide us", "decide_custom us",
           "built-in runs", "custom runs"], rows)


if __name__ == "__main__":
    main()
