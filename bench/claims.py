"""The numbers behind docs/paper-notes.md: python -m bench.claims [--seeds 20]. fleet sim, but
for the tracker section (fleet run: the tracker's noise exists only there).

Each section prints what one sentence of the notes rests on: Theorem 4's energy over gains and
graphs, the printed (18) at kappa = -0.3, the centre spread's decay time, the time to the loose
criterion over seeds (Fig. 8 and Fig. 11), twisted states of (4) on rings, even rings, and
where f of Definition 4 goes negative.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from fleet.analysis import metrics as M
from fleet.analysis.summary import evaluate, series
from fleet.config_io import load_experiment, parse_experiment, with_overrides
from fleet.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper"
HALF = {"area": [-1, 1, -1, 1], "min_separation": 0.3, "heading": [-1.5, 1.5]}


def base(**over):
    d = {"name": "claims", "seed": 0, "duration_s": 30.0, "robots": {"count": 5, "random": HALF},
         "topology": "ring", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}}
    d.update(over)
    return parse_experiment(d)


def energy_eq38(r, kappa1, kappa_p, d0):
    """w = -kappa1/2 <v, L v> + kappa_p sum_i f_i (eq. 38) at every sample."""
    g = r.exp.graph()
    lap = g.laplacian()
    v = np.stack([np.cos(r.theta), np.sin(r.theta)], axis=-1)  # (T, n, 2)
    align = np.einsum("tik,ij,tjk->t", v, lap, v)
    pot = np.array([M.potential(xy, g.edges, d0) for xy in r.xy])
    return -kappa1 / 2 * align + kappa_p * pot


def theorem4(seeds: int) -> None:
    print("\nTheorem 4: does the energy (38) decrease along (23)? (n = 5, headings in a half circle, 30 s, dt 0.01)")
    print(f"{'kappa1':>7} {'kappa_p':>7} {'d0':>4} {'graph':>6}  runs where it rises")
    for kappa1, kp, d0 in ((-0.5, 0.1, 0.6), (-0.1, 0.05, 1.0)):
        for graph in ("ring", "path"):
            rises = 0
            for seed in range(seeds):
                exp = base(seed=seed, dt_s=0.01, topology=graph,
                           robots={"count": 5, "random": HALF, "omega_max": 100.0},
                           law={"name": "parallel-heading", "kappa": kappa1},
                           avoidance={"enabled": True, "kappa_p": kp, "d0": d0})
                w = energy_eq38(simulate(exp), kappa1, kp, d0)
                rises += bool(np.any(np.diff(w) > 1e-9 * max(1.0, abs(w[0]))))
            print(f"{kappa1:>7} {kp:>7} {d0:>4} {graph:>6}  {rises}/{seeds}")


def printed18(seeds: int) -> None:
    print("\n(18) as printed, kappa = -0.3, Fig. 12 config (zoh, 20 Hz)")
    cfg = load_experiment(PAPER / "fig12_parallel_vision.yaml")
    sat, passed = [], 0
    for seed in range(seeds):
        exp = with_overrides(cfg, seed=seed, integrator="zoh",
                             law={"name": "parallel-vision", "kappa": -0.3, "form": "printed"})
        r = simulate(exp)
        s = evaluate(r.exp, r.t, r.xy, r.theta)
        sat.append(r.counts["saturated"] / (r.counts["steps"] * exp.robots.n))
        passed += bool(s["passed"])
    sat = np.array(sat) * 100
    print(f"seeds saturating {np.sum(sat > 0)}/{seeds}; robot-steps at the limit: median {np.median(sat):.1f} %, "
          f"max {sat.max():.1f} %; strict criterion passed {passed}/{seeds}")


def centre_tau(seeds: int) -> None:
    print("\nFig. 8: decay time of the centre spread (log-linear fit while it falls from 30 cm to 3 cm)")
    cfg = load_experiment(PAPER / "fig08_circle_complete.yaml")
    taus = []
    for seed in range(seeds):
        exp = with_overrides(cfg, seed=seed, duration_s=250.0)
        r = simulate(exp)
        cs = series(r.exp, r.xy, r.theta)["centre_spread"]
        m = (cs < 0.3) & (cs > 0.03) & (r.t > 10)
        if m.sum() > 20:
            slope = np.polyfit(r.t[m], np.log(cs[m]), 1)[0]
            taus.append(-1.0 / slope)
    q = np.percentile(taus, [0, 50, 100])
    print(f"tau over {len(taus)} seeds: min {q[0]:.1f} s, median {q[1]:.1f} s, max {q[2]:.1f} s")


def loose_times(seeds: int) -> None:
    print("\nTime to the loose criteria over seeds (last entry, holding to the end)")
    for name, dur in (("fig08_circle_complete", 150.0), ("fig11_ring_avoidance", 240.0)):
        cfg = load_experiment(PAPER / f"{name}.yaml")
        rows = {0.05: [], 0.1: []}
        strict = []
        for seed in range(seeds):
            r = simulate(with_overrides(cfg, seed=seed, duration_s=dur))
            s = series(r.exp, r.xy, r.theta)
            for thr in rows:
                rows[thr].append(M.settling_time(r.t, s["R"] <= thr))
            strict.append(evaluate(r.exp, r.t, r.xy, r.theta)["settling_time"])
        for thr, ts in rows.items():
            ok = [t for t in ts if t is not None]
            print(f"{name}: |p| < {thr}: {len(ok)}/{seeds} seeds, p10/p50/p90 "
                  f"{np.percentile(ok, 10):.1f} / {np.percentile(ok, 50):.1f} / {np.percentile(ok, 90):.1f} s")
        ok = [t for t in strict if t is not None]
        print(f"{name}: strict: {len(ok)}/{seeds} seeds, p10/p50/p90 {np.percentile(ok, 10):.1f} / "
              f"{np.percentile(ok, 50):.1f} / {np.percentile(ok, 90):.1f} s")


def twisted(seeds: int) -> None:
    print("\n(4) on rings from uniform headings: twisted states (no consensus: R < 0.1 after 200 s)")
    for n in (5, 6, 8):
        tw = 0
        for seed in range(seeds):
            exp = base(seed=seed, duration_s=200.0, topology="ring",
                       robots={"count": n, "random": {"area": [-2, 2, -2, 2], "min_separation": 0.3}},
                       law={"name": "parallel-heading", "kappa": -0.3})
            r = simulate(exp)
            tw += bool(M.order_parameter(r.theta[-1]) < 0.1)
        print(f"n = {n}: twisted {tw}/{seeds}")


def even_rings(seeds: int) -> None:
    print("\n(19) on even rings (no avoidance): closest approach at the end")
    for n in (4, 6):
        close = 0
        for seed in range(seeds):
            exp = base(seed=seed, duration_s=300.0, topology="ring",
                       robots={"count": n, "random": {"area": [-1.5, 1.5, -1.5, 1.5], "min_separation": 0.3}})
            r = simulate(exp)
            close += bool(M.min_distance(r.xy[-1]) < 0.05)
        print(f"n = {n}: robots on top of each other (< 5 cm) in {close}/{seeds}")


def potential_sign() -> None:
    print("\nDefinition 4 asks f >= 0; min f = f(d0) = 1 + log d0")
    for d0 in (0.2, 1 / math.e, 0.5, 1.0):
        print(f"d0 = {d0:.3f}: min f = {1 + math.log(d0):+.3f}")


SCALED = ("bias_xy", "bias_theta_deg", "correlated_xy", "correlated_theta_deg")


def tracker_noise(scales=(0, 1, 2, 4)) -> None:
    """fleet run (lockstep, the real tracker and agents) of the paper's experiments under the
    default tracker (scale 1: bias, correlated error, lost tracks, slip), under white noise only
    (0, the paper's stated tracker, as configs/paper/ runs) and with bias and correlated error
    scaled up; Fig. 8 at every scale, the others at 0 and 1."""
    import json
    import subprocess
    import sys
    import tempfile

    import yaml

    from fleet.config import Camera

    print("\nthe paper's experiments under the tracker's noise (fleet run, lockstep, seed 1)")
    print(f"{'experiment':>32} {'scale':>5} {'fused cm/deg':>12} {'strict':>8} {'loose':>7} {'spread cm':>9} "
          f"{'spacing deg':>11} {'min dist':>8}")
    for name in sorted(p.name for p in PAPER.glob("*.yaml")):
        for scale in scales if name.startswith("fig08") else scales[:2]:
            doc = yaml.safe_load((PAPER / name).read_text())
            doc.pop("noise")  # the default tracker ...
            if scale == 0:
                doc["noise"] = yaml.safe_load((PAPER / name).read_text())["noise"]  # ... or the paper's
            elif scale != 1:
                doc["noise"] = {"camera": {k: scale * Camera.model_fields[k].default for k in SCALED}}
            with tempfile.TemporaryDirectory() as d:
                cfg = Path(d) / name
                cfg.write_text(yaml.safe_dump(doc))
                subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(Path(d) / "run"),
                                "--quiet"], cwd=ROOT, check=False)
                s = json.loads((Path(d) / "run" / "summary.json").read_text())
            f = s["final"]
            err = s.get("tracking_error") or {}
            fused = f"{100 * err.get('rms_xy_m', float('nan')):.1f}/{err.get('rms_theta_deg', float('nan')):.1f}"
            fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
            spread = f.get("centre_spread")
            spacing = f.get("spacing_error")
            print(f"{name.removesuffix('.yaml'):>32} {scale:>5} {fused:>12} {fmt(s['settling_time']):>8} "
                  f"{fmt(s['settling_time_loose']):>7} {fmt(None if spread is None else 100 * spread):>9} "
                  f"{fmt(None if spacing is None else math.degrees(spacing)):>11} {s['min_distance_overall']:>8.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("only", nargs="*", help="sections: theorem4 printed18 tau loose twisted even potential "
                                            "tracker (fleet run, several minutes)")
    args = ap.parse_args()
    sections = {"theorem4": lambda: theorem4(min(args.seeds, 10)), "printed18": lambda: printed18(min(args.seeds, 10)),
                "tau": lambda: centre_tau(min(args.seeds, 10)), "loose": lambda: loose_times(args.seeds),
                "twisted": lambda: twisted(args.seeds), "even": lambda: even_rings(min(args.seeds, 10)),
                "potential": potential_sign, "tracker": tracker_noise}
    for name in args.only or sections:
        sections[name]()


if __name__ == "__main__":
    main()
