"""The end of a run: was it observed, the one verdict (fleet.run.verdict.decide), summary.json,
the console's closing lines and the exit code, so the file a script reads says what the console
says. One part of a run (fleet.run.context), reading the routers' restarts and what the
recording holds."""

from __future__ import annotations

import json
from pathlib import Path

from fleet.analysis.report import analyze
from fleet.analysis.summary import format_summary
from fleet.errors import RecordingError
from fleet.run import host_cpu, verdict
from fleet.run.context import RunContext
from fleet.run.progress import Progress
from fleet.run.recorder.link import Recording
from fleet.run.routers import Routers


class Reporting:
    def __init__(self, ctx: RunContext, routers: Routers, recording: Recording):
        self.ctx = ctx
        self.routers = routers
        self.recording = recording

    def tracker_counts(self, progress: Progress) -> dict:
        """The tracker's counts: its last event, or (when that never arrived, e.g. the router
        died for good) the final counts a local tracker printed as it exited."""
        if progress.tracker_final is None:
            tr = self.ctx.child("tracker")
            return verdict.tracker_exit_counts(tr.log if tr is not None else None) or progress.tracker_counts
        return progress.tracker_counts

    def observed(self, reason: str, progress: Progress) -> dict:
        """Was the run observed? Which of router, tracker, recorder failed, and how many ticks
        the recording misses."""
        ctx, exp = self.ctx, self.ctx.exp
        tr = ctx.child("tracker")
        ran = verdict.tracker_ticks(tr.log if tr is not None else None, progress.tracker_final)
        rec = self.recording.recorder  # what the file holds is the recorder process's to say
        recorded = rec.recorded() if rec is not None else 0
        rt = exp.clock.mode == "realtime"
        tc = self.tracker_counts(progress)
        return {"ticks_run": ran, "ticks_recorded": recorded, "router_restarts": self.routers.restarts,
                "link_gaps_s": rec.gaps(exp.tracker.watchdog_s) if rec is not None else {},
                "tracking_error": progress.tracking_error(), "faults": ctx.faults,
                "missed_frac": verdict.missed_frac(tc, len(ctx.ids)) if rt else None,
                "host_cpu": host_cpu.between(ctx.cpu_at_start, host_cpu.snapshot()),
                "failures": verdict.failures(reason, ran, recorded, tc,
                                             exp.clock.max_lag_s if rt else None,
                                             (exp.clock.max_missed_frac, len(ctx.ids)) if rt else None,
                                             (rec.missing_ticks(ran) if rec is not None else [(0, ran - 1)])
                                             if ran else None)}

    def report(self, mcap_path: Path, reason: str, progress: Progress) -> int:
        """The run's one verdict (verdict.decide), written to summary.json, printed, and returned
        as the exit code: the file a script reads says what the console says."""
        ctx, exp = self.ctx, self.ctx.exp
        observed = self.observed(reason, progress)
        tr = ctx.child("tracker")
        tracker_counts = self.tracker_counts(progress)
        failures = observed["failures"] + [f"{name} exited with code {code}" for name, code in ctx.died.items()]
        if self.recording.disk_full:  # one line that says what happened, instead of "recorder died"
            part = mcap_path.with_name(mcap_path.name + ".part")
            where = (f"the recording is closed where it stopped ({mcap_path})" if mcap_path.exists() else
                     f"what was written is in {part} (fleet recover {part} rewrites it)")
            failures = [f"the disk filled under {ctx.folder}: {where}"] + [f for f in failures if f != "recorder died"]
        try:
            summary = analyze(mcap_path)
        except RecordingError as exc:
            summary = {"error": str(exc), "formation_passed": False, "criterion": exp.criterion_kind()}
            failures += progress.world_faults  # what the world said, though no formation was recorded
            failures.append(f"no formation to judge: {exc}")
        else:  # what only the file shows: holes in its timeline; and the bodies' contacts
            failures += [f for f in summary["recording"]["failures"] if "hole" in f]
            failures += summary.get("world_faults", [])
            failures += summary.get("law_faults", [])
            if summary.get("contact_failure"):
                failures.append(summary["contact_failure"])
        v = verdict.decide(reason, exp.criterion_kind(), summary["formation_passed"], failures)
        summary.pop("verdict_detail", None)  # the run's verdict is decide's: what it saw, and the file
        summary.update(run=ctx.run, reason=reason, tracker_counts=tracker_counts,
                       agent_counts=progress.agent_counts, died=ctx.died, malformed_by_key=progress.malformed,
                       exit_codes={c.name: c.proc.returncode for c in ctx.children}, processes=self.recording.processes,
                       **{**observed, **v})
        try:
            (ctx.folder / "summary.json").write_text(json.dumps(summary, indent=2))
        except OSError as exc:  # a full disk: the console still says everything
            ctx.say(f"summary.json not written: {exc.strerror}")
        if "error" in summary:
            ctx.say(f"run {ctx.run} recorded no formation ({reason}): {summary['error']}"
                     + (f"\ntracker log {tr.log}:\n{tr.tail(4)}" if tr is not None else ""))
        else:
            ctx.say(f"recorded {summary['messages']} messages to {mcap_path}")
            for line in verdict.report_lines(observed, tracker_counts, exp.tracker.watchdog_s):
                ctx.say(line)
            ctx.say(format_summary(summary))
        for line in verdict.verdict_lines(v):
            ctx.say(line)
        return v["exit_code"]
