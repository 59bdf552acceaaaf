"""What a long command shows while it runs: a progress bar on a terminal, plain lines in a log."""

import sys
import time


def progress_bar(console_progress):
    """A `swarmcomm.runs.train` progress callback drawing a rich progress bar."""
    task_id = None

    def report(iteration: int, total: int, metrics: dict[str, float]) -> None:
        nonlocal task_id
        info = (
            f"return {metrics['return_mean']:9.1f}  kl {metrics['kl']:.4f}  "
            f"{metrics['agent_steps_per_s']:8,.0f} agent-steps/s"
        )
        if task_id is None:
            task_id = console_progress.add_task("train", total=total, completed=0, info="")
        console_progress.update(task_id, completed=iteration, total=total, info=info)

    return report


def make_progress():
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("iteration"),
        MofNCompleteColumn(),
        BarColumn(),
        TextColumn("{task.fields[info]}"),
        TimeRemainingColumn(),
    )


def make_sweep_display(total: int | None = None):
    """A live progress bar on a terminal; plain progress lines otherwise (a log, nohup, CI)."""
    return SweepBar(total) if sys.stdout.isatty() else SweepLog()


class SweepLog:
    """Plain lines: each cell started or ended at once, and a summary every ``every_s``."""

    def __init__(self, every_s: float = 60.0, out=None) -> None:
        self.every_s = every_s
        self.out = out or sys.stdout
        self.last_summary: float | None = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def print(self, text: str) -> None:
        stamp = time.strftime("%H:%M:%S")
        print(f"{stamp} {text}", file=self.out, flush=True)

    def __call__(self, report) -> None:
        for event in report.events:
            self.print(event)
        now = time.monotonic()
        if self.last_summary is not None and now - self.last_summary < self.every_s:
            return
        self.last_summary = now
        c = report.counts
        eta = "--" if report.eta_s is None else f"{report.eta_s / 60:.0f} min"
        self.print(
            f"cells: {c['finished']} finished, {c['running']} running, {c['failed']} failed, "
            f"{c['pending']} pending; elapsed {report.elapsed_s / 60:.0f} min, eta {eta}"
        )
        for line in report.running:
            self.print(f"  {line}")
        for line in report.waiting:
            self.print(f"  elsewhere: {line}")


class SweepBar:
    """A rich progress bar: cells done / running / failed / pending and an ETA."""

    def __init__(self, total: int | None = None) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        self.progress = Progress(
            TextColumn("cells"),
            MofNCompleteColumn(),
            BarColumn(),
            TextColumn("{task.fields[info]}"),
        )
        self.total = total

    def __enter__(self):
        self.progress.__enter__()
        self.task = self.progress.add_task("sweep", total=self.total, info="")
        return self

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def print(self, text: str) -> None:
        self.progress.console.print(text)

    def __call__(self, report) -> None:
        for event in report.events:
            self.print(event)
        c = report.counts
        eta = "--" if report.eta_s is None else f"{report.eta_s / 60:.1f} min"
        elsewhere = f" ({len(report.waiting)} elsewhere)" if report.waiting else ""
        info = (
            f"done {c['finished']}  running {c['running']}{elsewhere}  failed {c['failed']}  "
            f"pending {c['pending']}  eta {eta}"
        )
        total = sum(c.values())  # the sweep being run (reproduce runs more than one)
        self.progress.update(self.task, total=total, completed=c["finished"], info=info)
