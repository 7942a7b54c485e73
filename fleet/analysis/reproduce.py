"""fleet reproduce: every paper experiment with fleet sim and fleet run, analysed, plotted,
tabulated as Markdown (the README's paper table)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from fleet.analysis.plots import compare, plot
from fleet.analysis.report import analyze

PAPER = {
    "fig08_circle_complete.yaml": ("Fig. 8", "balanced circle r = 1 m at ~25 s"),
    "fig10_circle_complete_avoidance.yaml": ("Fig. 10", "balanced circle r = 1 m at ~36 s, no close approach"),
    "fig11_ring_avoidance.yaml": ("Fig. 11", "star polygon {5/3} at ~80 s"),
    "fig12_parallel_vision.yaml": ("Fig. 12", "parallel formation (Gazebo, no time given)"),
}


def _fmt_t(v):
    return "not reached" if v is None else f"{v:.1f} s"


def _cell(s: dict) -> str:
    c = s.get("contacts", {}).get("count", 0)
    return (f"strict {_fmt_t(s['settling_time'])} / loose {_fmt_t(s['settling_time_loose'])}; "
            f"{s['shape']}; min distance {s['min_distance_overall']:.2f} m, "
            f"{'no contact' if not c else f'{c} contact(s)'}")


def reproduce(configs_dir: Path, out: Path, animate: bool = False) -> str:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    mcaps = {}
    for name, (fig, claim) in PAPER.items():
        cfg = configs_dir / name
        stem = name.removesuffix(".yaml")
        sim_path = out / f"{stem}-sim.mcap"
        subprocess.run([sys.executable, "-m", "fleet", "sim", str(cfg), "--out", str(sim_path)], check=False,
                       capture_output=True)
        run_dir = out / f"{stem}-run"
        print(f"{fig}: fleet run {cfg} ...", flush=True)
        subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(run_dir), "--quiet"], check=False)
        run_path = run_dir / "run.mcap"
        s_sim, s_run = analyze(sim_path), analyze(run_path)
        plot(sim_path, out, name=f"{stem}-sim")
        plot(run_path, out, name=f"{stem}-run", with_animation=animate)
        mcaps[stem] = (sim_path, run_path)
        rows.append(f"| {fig} | {claim} | {_cell(s_sim)} | {_cell(s_run)} |")
        (out / f"{stem}-summary.json").write_text(json.dumps({"sim": s_sim, "run": s_run}, indent=2))
    a = mcaps["fig08_circle_complete"][1]
    b = mcaps["fig10_circle_complete_avoidance"][1]
    cmp = compare(a, b, out)
    cmp.rename(out / "fig09-potential-compare.png")
    header = ("| paper | paper's result | fleet sim (bodies, safety filter) | fleet run (5 agents + tracker over Zenoh, "
              "the paper's stated tracker noise, bodies, safety filter) |\n"
              "|---|---|---|---|")
    table = header + "\n" + "\n".join(rows)
    (out / "table.md").write_text(table + "\n")
    # the recordings are large and reproducible: keep plots, summaries and the table
    for stem, (sim_path, run_path) in mcaps.items():
        sim_path.unlink(missing_ok=True)
    return table
