"""Does the noise-derived strict criterion (fleet.analysis.tolerances) call formed runs formed,
and unformed ones unformed?

Formed: the networked sweeps configs/sweeps/criterion/{fig08,fig12}_noise.yaml (the paper's
experiment under the paper's white camera, fleet's default one and twice its bias and
correlated error; 5 seeds; fleet sweep --networked, the tracker's real noise) give each run's
verdict under the tolerances its tracker gives, beside the paper's fixed ones.

Unformed, judged with the widest tolerances of those trackers (a criterion made lenient by
noise must still refuse these): Fig. 8's law with the unstable kappa sign (kappa omega0 < 0,
which the config refuses: built here past the validator), Fig. 8 on a graph broken in two
({r1, r2} and {r3, r4, r5}: two circles), and the Fig. 8 runs of the sweep cut at 10 s (the
loose criterion is reached at ~21 s). Their trajectories are fleet sim's (exact poses):
noise would make them no more formed.

    python -m bench.criterion            # runs the sweeps first (~15 min on 2 cores)
    python -m bench.criterion --rows DIR # DIR holds fig08/ and fig12/ sweep folders already run
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

from fleet.analysis import tolerances as T
from fleet.analysis.report import load, tolerances_of
from fleet.analysis.summary import evaluate
from fleet.config import Law, Topology
from fleet.config_io import load_experiment
from fleet.control.graph import make_graph
from fleet.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = {"fig08": "configs/sweeps/criterion/fig08_noise.yaml", "fig12": "configs/sweeps/criterion/fig12_noise.yaml"}
LEVELS = {"bias_xy=0.02": "default x 2", "bias_xy=0.0": "paper (white)", "{}": "default"}  # the longer key first
CUT_S = 10.0


def _level(params: str) -> str:
    for k, name in LEVELS.items():
        if k in params.replace(" ", "").replace("'", "").replace(":", "="):
            return name
    return params


def run_sweeps(out: Path) -> None:
    for name, spec in SWEEPS.items():
        subprocess.run([sys.executable, "-m", "fleet", "sweep", str(ROOT / spec), "--networked", "--out",
                        str(out / name), "--quiet"], check=False)


def formed(rows_dir: Path) -> tuple[list[dict], dict]:
    """Each networked run: its tracker's level, measured fused error, its verdict under the
    derived tolerances and under the paper's; and the widest tolerances met."""
    table, widest = [], {}
    for name in SWEEPS:
        with open(rows_dir / name / "rows.csv") as f:
            rows = list(csv.DictReader(f))
        for row in rows:
            folder = rows_dir / name / "runs" / row["run_dir"]
            summary = json.loads((folder / "summary.json").read_text())
            run = load(folder / "run.mcap")
            tol = tolerances_of(run)
            derived = evaluate(run.exp, run.t, run.xy, run.theta, run.contacts, run.v, tol)
            paper = evaluate(run.exp, run.t, run.xy, run.theta, run.contacts, run.v,
                             T.derive(run.exp, 0.0, 0.0, "the paper's"))
            cut = run.t <= CUT_S
            early = evaluate(run.exp, run.t[cut], run.xy[cut], run.theta[cut], None, None, tol) if name == "fig08" else None
            te = summary.get("tracking_error", {})
            level = _level(row.get("p.noise.camera", ""))
            table.append({"exp": name, "level": level, "seed": row["p.seed"],
                          "fused": f"{100 * te.get('rms_xy_m', 0):.1f} cm / {te.get('rms_theta_deg', 0):.1f} deg",
                          "tol": T.describe(tol.as_dict(), derived["criterion"]).split(" = ")[0][11:],
                          "derived": derived["formation_passed"], "settle": derived["settling_time"],
                          "paper": paper["formation_passed"], "paper_settle": paper["settling_time"],
                          "cut": None if early is None else early["formation_passed"],
                          "final": _final(derived)})
            kind = derived["criterion"]
            if tol.centre_error >= widest.get(kind, (None, -1.0))[1]:
                widest[kind] = ((tol.error_xy, tol.error_theta), tol.centre_error)
    return table, widest


def _final(s: dict) -> str:
    f = s["final"]
    if s["criterion"] == "circle":
        return (f"spread {100 * f['centre_spread']:.1f} cm, radius err {100 * f['radius_error']:.1f} cm, "
                f"spacing {math.degrees(f['spacing_error']):.1f} deg")
    return f"heading spread {math.degrees(f['heading_spread']):.1f} deg"


def unformed(widest: dict) -> list[dict]:
    """fleet sim trajectories that are no formation, judged with the exact, and the widest
    noise-derived, tolerances."""
    base = load_experiment(ROOT / "configs" / "paper" / "fig08_circle_complete.yaml")
    base = base.model_copy(update={"duration_s": 300.0})
    errors = {"exact": (0.0, 0.0), "widest": widest.get("circle", ((0.0, 0.0), 0))[0]}
    out = []
    for seed in range(1, 6):
        bad_sign = base.model_copy(update={"seed": seed, "law": Law.model_construct(
            **{**base.law.model_dump(), "kappa": -base.law.kappa})})
        broken = base.model_copy(update={"seed": seed, "topology": Topology(kind="edges", edges=[
            ("r1", "r2"), ("r3", "r4"), ("r4", "r5"), ("r3", "r5")])})
        broken.__dict__["_graph"] = make_graph("edges", 5, [(0, 1), (2, 3), (3, 4), (2, 4)])  # past the validator
        for case, exp in (("kappa sign unstable", bad_sign), ("graph in two", broken)):
            r = simulate(exp)
            for which, (exy, eth) in errors.items():
                tol = T.derive(exp, exy, eth, which)
                s = evaluate(exp, r.t, r.xy, r.theta, r.contacts, r.v, tol)
                out.append({"case": case, "seed": seed, "tolerances": which,
                            "tol": T.describe(tol.as_dict(), "circle").split(" = ")[0][11:],
                            "passed": s["formation_passed"], "final": _final(s)})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=Path, help="folder with fig08/ and fig12/ sweeps already run")
    ap.add_argument("--json", type=Path, help="write the tables here too")
    args = ap.parse_args(argv)
    rows_dir = args.rows
    if rows_dir is None:
        rows_dir = ROOT / "sweeps" / "criterion"
        run_sweeps(rows_dir)
    table, widest = formed(rows_dir)
    print("| experiment | tracker | seed | fused error (measured) | strict tolerances | passes (derived) | "
          "strict at | passes (paper's) | paper's at | cut at 10 s passes | final |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in table:
        st = "-" if r["settle"] is None else f"{r['settle']:.1f} s"
        ps = "-" if r["paper_settle"] is None else f"{r['paper_settle']:.1f} s"
        cut = "" if r["cut"] is None else ("yes" if r["cut"] else "no")
        print(f"| {r['exp']} | {r['level']} | {r['seed']} | {r['fused']} | {r['tol']} | "
              f"{'yes' if r['derived'] else 'NO'} | {st} | {'yes' if r['paper'] else 'no'} | {ps} | {cut} | {r['final']} |")
    bad = unformed(widest)
    print()
    print("| unformed case | seed | tolerances | strict tolerances | passes | final |")
    print("|---|---|---|---|---|---|")
    for r in bad:
        print(f"| {r['case']} | {r['seed']} | {r['tolerances']} | {r['tol']} | {'YES' if r['passed'] else 'no'} | "
              f"{r['final']} |")
    if args.json:
        args.json.write_text(json.dumps({"formed": table, "unformed": bad}, indent=2, default=str))
    wrong = [r for r in bad if r["passed"]] + [r for r in table if r["cut"]]
    return 1 if wrong else 0


if __name__ == "__main__":
    raise SystemExit(main())
