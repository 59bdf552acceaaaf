"""The ``platform`` command."""

import argparse
import contextlib
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from swarmcomm.env import EnvConfig, SwarmEnv, make_env
from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS
from swarmcomm.plugins import PluginError
from swarmcomm.protocols import available_protocols
from swarmcomm.render import write_gif
from swarmcomm.runs import stopping
from swarmcomm.runs.paths import results_dir
from swarmcomm.runs.stopping import SignalStop
from swarmcomm.tasks import available_tasks, get_task


def smooth_random_actions(
    rng: np.random.Generator, shape: tuple[int, ...], previous: np.ndarray, persistence: float = 0.9
) -> np.ndarray:
    """Random wheel commands that change smoothly (an AR(1) process in [-1, 1])."""
    noise = rng.normal(0.0, 0.5, size=shape)
    return np.clip(persistence * previous + (1 - persistence) * 3.0 * noise, -1.0, 1.0)


def cmd_demo(args: argparse.Namespace) -> int:
    env, act, driver = demo_setup(args)
    obs = env.reset()
    frames = [env.render(size=args.size)]
    total = 0.0
    for step in range(1, args.steps + 1):
        obs, reward, _, _ = env.step(act(obs))
        total += float(reward[0])
        if step % args.every == 0:
            frames.append(env.render(size=args.size))
    name = f"{env.config.task}-{env.config.protocol}-seed{args.seed}"
    if args.checkpoint:
        name = f"{Path(args.checkpoint).stem}-seed{args.seed}"
    if args.run:
        name = f"{args.run[:8]}-seed{args.seed}"
    out = args.out or results_dir() / f"demo-{name}.gif"
    path = write_gif(frames, Path(out), fps=args.fps)
    print(f"return over {args.steps} steps ({driver}): {total:.1f}")
    print(path)
    return 0


def demo_setup(args: argparse.Namespace):
    """The demo's arena, its controller and the controller's name in words."""
    if args.checkpoint and args.run:
        raise ValueError("give --checkpoint PATH or --run RUN_ID, not both")
    if args.checkpoint or args.run:
        import torch

        from swarmcomm.learn import load_policy
        from swarmcomm.runs.policies import load_policy_file
        from swarmcomm.runs.tracking import load_checkpoint, open_store

        if args.run:
            state = load_checkpoint(open_store(args.tracking_uri), args.run)
            config, policy = load_policy(state)
            source = f"run {args.run}"
        else:
            config, policy = load_policy_file(Path(args.checkpoint))
            source = Path(args.checkpoint).name
        env_config = config.env_config(n_envs=1, n_agents=args.agents, seed=args.seed)
        # The last frame of one episode shows its end, not the next episode's placement.
        env = SwarmEnv(env_config, auto_reset=args.steps > env_config.episode_steps)

        def mean_action(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return policy.mean_action(torch.from_numpy(obs)).numpy()

        return env, mean_action, f"the policy's mean actions, {source}"
    env = make_env(
        args.task,
        args.protocol or default_protocol(args.task),
        args.history,
        n_agents=args.agents,
        seed=args.seed,
        auto_reset=args.steps > EnvConfig.episode_steps,
    )
    if args.controller and args.controller != "random":
        from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS

        controller = SCRIPTED_CONTROLLERS[args.controller]
        return env, controller(env), f"the scripted controller {args.controller!r}"
    rng = np.random.default_rng(args.seed)
    actions = np.zeros((1, env.n_agents, env.act_dim))

    def smooth_random(obs: np.ndarray) -> np.ndarray:
        nonlocal actions
        actions = smooth_random_actions(rng, actions.shape, actions)
        return actions

    return env, smooth_random, "random smooth wheel commands"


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


def cmd_train(args: argparse.Namespace) -> int:
    from swarmcomm.learn import TrainConfig, budget
    from swarmcomm.runs import train as runs_train

    if args.resume:
        with stopping.handling(), resumable_hint(args.resume), make_progress() as progress:
            run_id = runs_train.resume(
                args.resume,
                args.tracking_uri,
                args.iterations,
                progress_bar(progress),
                args.device or "auto",
                args.rollout_device or "cpu",
            )
        print(f"run {run_id} resumed and finished")
        return 0
    settings = budget(args.budget) if args.budget else {}
    overrides = {
        "task": args.task,
        "protocol": args.protocol,
        "history": args.history,
        "seed": args.seed,
        "iterations": args.iterations,
        "episodes_per_iter": args.episodes_per_iter,
        "n_envs": args.n_envs,
        "device": args.device,
        "rollout_device": args.rollout_device,
    }
    settings.update({k: v for k, v in overrides.items() if v is not None})
    if args.episodes_per_iter is None and args.n_envs is not None:
        settings["episodes_per_iter"] = max(
            args.n_envs, settings.get("episodes_per_iter", 0) // args.n_envs * args.n_envs
        )
    config = TrainConfig().with_overrides(**settings)
    started: list[str] = []
    with stopping.handling(), resumable_hint(started), make_progress() as progress:
        run_id = runs_train.train(
            config,
            args.tracking_uri,
            args.experiment,
            progress_bar(progress),
            on_start=started.append,
        )
    print(f"run {run_id} finished ({config.iterations} iterations)")
    print(run_id)
    return 0


@contextlib.contextmanager
def resumable_hint(run: str | list[str]):
    """A training stopped by a signal says how to continue it (``run``: its id, or a list that
    receives it when the run starts)."""
    try:
        yield
    except SignalStop as stop:
        run_id = run if isinstance(run, str) else (run[0] if run else None)
        if run_id:
            stop.hint = f"continue with `platform train --resume {run_id}`"
        raise


def cmd_evaluate(args: argparse.Namespace) -> int:
    from swarmcomm.learn import TrainConfig
    from swarmcomm.learn.evaluate import evaluate_policy, evaluate_random, evaluate_scripted
    from swarmcomm.runs import train as runs_train

    agents = parse_agents(args.agents)
    sources = [bool(args.run_id), bool(args.checkpoint), bool(args.controller)]
    if sum(sources) != 1:
        raise ValueError("give exactly one of RUN_ID, --checkpoint PATH or --controller NAME")
    if args.run_id:
        rows = runs_train.evaluate_run(
            args.run_id, agents, args.episodes, args.tracking_uri, args.seed
        )
    elif args.checkpoint:
        from swarmcomm.runs.policies import load_policy_file

        config, policy = load_policy_file(Path(args.checkpoint))
        rows = [evaluate_policy(policy, config, n, args.episodes, args.seed) for n in agents]
    else:
        config = TrainConfig(task=args.task, protocol=args.protocol or default_protocol(args.task))
        if args.controller == "random":
            rows = [evaluate_random(config, n, args.episodes, args.seed) for n in agents]
        else:
            rows = [
                evaluate_scripted(args.controller, config, n, args.episodes, args.seed)
                for n in agents
            ]
    names = list(rows[0])
    print("  ".join(f"{n:>12s}" for n in names))
    for row in rows:
        print(
            "  ".join(f"{row[n]:12.3f}" if n != "agents" else f"{int(row[n]):12d}" for n in names)
        )
    return 0


def default_protocol(task: str) -> str:
    return get_task(task).default_protocol


def cmd_export_policy(args: argparse.Namespace) -> int:
    from swarmcomm.runs.policies import export_policy

    path = export_policy(args.run_id, Path(args.out), args.tracking_uri)
    print(path)
    print(path.with_suffix(".json"))
    return 0


def parse_agents(text: str) -> list[int]:
    """``"5,10,20"`` -> ``[5, 10, 20]``; swarm sizes must be >= 1."""
    try:
        agents = [int(a) for a in text.split(",") if a.strip()]
    except ValueError:
        raise ValueError(f"--agents must be comma-separated integers, got {text!r}") from None
    if not agents or min(agents) < 1:
        raise ValueError(f"--agents must list swarm sizes >= 1, got {text!r}")
    return agents


def cmd_reproduce(args: argparse.Namespace) -> int:
    from swarmcomm.reproduce import Options, reproduce

    options = Options(
        budget=args.budget,
        seeds=args.seeds,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        sizes=parse_agents(args.agents),
        episodes=args.episodes,
        report=Path(args.report),
        figures=Path(args.figures) if args.figures else None,
        tracking_uri=args.tracking_uri,
        experiment=args.experiment,
        retries=args.retries,
        train=not args.no_train,
        supplements=args.supplement,
        force=args.force,
        device=args.device,
        rollout_device=args.rollout_device,
        gpus_per_cell=args.gpus_per_cell,
    )
    with make_sweep_display() as show:  # its total follows the sweep being run
        path = reproduce(options, show, log=show.print)
    print(path)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from swarmcomm.runs.executors import make_executor
    from swarmcomm.runs.registry import load_sweep, unique_cells
    from swarmcomm.runs.sweep import cell_states, run_sweep
    from swarmcomm.runs.tracking import open_store

    sweep = load_sweep(args.name, args.seeds, args.budget, args.device, args.rollout_device)
    cells = unique_cells(sweep)
    if args.dry_run:
        print(f"sweep {sweep.name}: {len(sweep.cells)} cells, {len(cells)} unique trainings")
        for cell in cells:
            print(f"  {cell.sweep:14s} {cell.variant:10s} seed {cell.seed}  key {cell.key}")
        return 0
    executor = make_executor(args.backend, args.ray_address, args.workers, args.gpus_per_cell)
    try:
        with make_sweep_display(len(cells)) as show:
            counts = run_sweep(
                sweep, executor, args.tracking_uri, args.experiment, args.retries, show
            )
    finally:
        executor.shutdown()
    print(
        f"sweep {sweep.name}: {counts['finished']} finished, {counts['failed']} failed "
        f"of {len(cells)} cells"
    )
    if counts["failed"]:
        states = cell_states(open_store(args.tracking_uri), args.experiment, cells)
        for cell in cells:
            if states[cell.key].status != "finished":
                why = states[cell.key].reason or "no reason recorded"
                print(f"  failed: {cell.sweep}/{cell.variant} seed {cell.seed}: {why}")
    return 0 if counts["failed"] == 0 else 1


def cmd_archive(args: argparse.Namespace) -> int:
    from swarmcomm.runs.archive import archive_runs, archive_sweeps
    from swarmcomm.runs.tracking import open_store

    if not args.sweeps and not args.run:
        raise ValueError("name at least one sweep or give --run RUN_ID")
    client = open_store(args.tracking_uri)
    out = Path(args.out)
    report = archive_runs(client, args.run, out, log=print)
    if args.sweeps:
        found = archive_sweeps(
            client,
            args.sweeps,
            out,
            args.experiment,
            args.seeds,
            args.budget,
            log=print,
            unfinished=args.unfinished,
        )
        report.written += found.written
        report.kept += found.kept
        report.unfinished += found.unfinished
        report.snapshots += found.snapshots
    runs = sum(1 for name in report.written if name.endswith(".zip"))
    print(
        f"archived {runs} runs to {out} ({len(report.kept)} were there already, "
        f"{len(report.unfinished)} cells not finished"
        + (f", {len(report.snapshots)} unfinished snapshots written)" if args.unfinished else ")")
    )
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from swarmcomm.runs.archive import import_archive
    from swarmcomm.runs.tracking import open_store

    client = open_store(args.tracking_uri)
    report = import_archive(client, Path(args.source), log=print)
    resumable = f", {len(report.resumable)} unfinished cells to resume" if report.resumable else ""
    print(
        f"imported {len(report.runs)} runs and {len(report.invocations)} sweep invocations "
        f"from {args.source} ({len(report.present)} runs were in the store already{resumable})"
    )
    return 0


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


def cmd_status(args: argparse.Namespace) -> int:
    from swarmcomm.runs.registry import unique_cells
    from swarmcomm.runs.sweep import cell_states
    from swarmcomm.runs.tracking import open_store

    client = open_store(args.tracking_uri)
    sweep = resolved(client, args.experiment, args.name, args.seeds, args.budget)
    cells = unique_cells(sweep)
    states = cell_states(client, args.experiment, cells)
    print(
        f"{'sweep':14s} {'variant':10s} {'seed':>4s}  {'state':9s} {'iter':>5s} "
        f"{'return':>10s}  run"
    )
    for cell in cells:
        st = states[cell.key]
        ret = "" if st.latest_return is None else f"{st.latest_return:10.1f}"
        origin = f"  (imported from {st.imported_from})" if st.imported_from else ""
        print(
            f"{cell.sweep:14s} {cell.variant:10s} {cell.seed:4d}  {st.status:9s} "
            f"{st.iterations:5d} {ret:>10s}  {st.run_id or ''}{origin}"
        )
    counts = {
        s: sum(1 for c in cells if states[c.key].status == s)
        for s in ("finished", "running", "failed", "dead", "pending")
    }
    print("  ".join(f"{k} {v}" for k, v in counts.items()))
    archived = sum(
        1 for c in cells if states[c.key].imported_from and states[c.key].status == "finished"
    )
    if archived:
        print(f"{archived} of the finished runs came from an archive (platform import)")
    failed = [c for c in cells if states[c.key].status in ("failed", "dead")]
    for cell in failed:
        why = states[cell.key].reason or "no reason recorded"
        print(f"why {cell.sweep}/{cell.variant} seed {cell.seed} failed: {why}")
    return 0


def resolved(client, experiment: str, name: str, seeds: int | None, budget: str | None):
    """The sweep as recorded in the store (see `resolve_sweep`); says which when several are."""
    from swarmcomm.runs.invocations import resolve_sweep

    sweep, note = resolve_sweep(client, experiment, name, seeds, budget)
    if note:
        print(f"note: {note}", file=sys.stderr)
    return sweep


def cmd_tune(args: argparse.Namespace) -> int:
    from swarmcomm.runs import tune

    study = tune.tune(
        args.task,
        args.protocol,
        args.history,
        args.trials,
        args.storage,
        args.workers,
        args.study,
        args.budget,
        args.tracking_uri,
        args.device,
    )
    states = Counter(t.state.name for t in study.trials)
    print(
        f"study {study.study_name}: "
        + ", ".join(f"{k.lower()} {v}" for k, v in sorted(states.items()))
    )
    completed = [t for t in study.trials if t.state.name == "COMPLETE"]
    if completed:
        print(
            f"best trial {study.best_trial.number}: return {study.best_value:.1f} "
            f"{study.best_trial.params}"
        )
        if args.export:
            path = tune.export_best(
                study, Path(args.export), args.task, args.protocol, args.history, args.budget
            )
            print(f"wrote {path}")
    elif args.export:
        raise ValueError("no completed trial yet: nothing to export")
    return 0


PLATFORM_EXPERIMENTS = ("sweeps", "swarmcomm", "tuning")


def cmd_ui(args: argparse.Namespace) -> int:
    from swarmcomm.runs.tracking import experiment_id, open_store

    client = open_store(args.tracking_uri)  # creates the local store when missing
    uri = client.tracking_uri
    ours = [e for e in client.search_experiments() if e.name in PLATFORM_EXPERIMENTS]
    for experiment in ours:  # stores written before experiments had a kind
        experiment_id(client, experiment.name)
    command = [
        sys.executable,
        "-m",
        "mlflow",
        "ui",
        "--backend-store-uri",
        uri,
        "--host",
        args.host,
        "--port",
        str(args.port),
        "--workers",
        "1",
    ]
    # A browser of runs needs no background job workers.
    env = {**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    print(f"MLflow UI on http://{args.host}:{args.port} (store {uri}); Ctrl-C stops it", flush=True)
    for experiment in ours:  # MLflow 3 opens its GenAI view unless the address asks for runs
        print(
            f"  {experiment.name}: http://{args.host}:{args.port}/#/experiments/"
            f"{experiment.experiment_id}?workflowType=machine_learning",
            flush=True,
        )
    return serve(command, env)


DASHBOARD_APP = Path(__file__).resolve().parents[2] / "dashboards" / "app.py"
# Streamlit runs the app's script when the first browser connects; the modules it imports are
# imported once per server. Importing them before the server starts makes the first view fast.
DASHBOARD_PRELOAD = (
    "import sys; import swarmcomm.analysis, swarmcomm.analysis.figures, "
    "swarmcomm.runs.invocations, plotly.graph_objects, streamlit; "
    "from streamlit.web.cli import main; sys.argv[0] = 'streamlit'; sys.exit(main())"
)


def cmd_dashboard(args: argparse.Namespace) -> int:
    from swarmcomm.runs.tracking import open_store

    uri = args.tracking_uri or open_store().tracking_uri
    command = [
        sys.executable,
        "-c",
        DASHBOARD_PRELOAD,
        "run",
        str(DASHBOARD_APP),
        "--server.address",
        args.host,
        "--server.port",
        str(args.port),
        "--server.headless",
        "true",
        "--browser.gatherUsageStats",
        "false",
        "--",
        "--tracking-uri",
        uri,
    ]
    print(f"dashboard on http://{args.host}:{args.port} (store {uri}); Ctrl-C stops it", flush=True)
    return serve(command)


def serve(command: list[str], env: dict[str, str] | None = None, grace_s: float = 10.0) -> int:
    """Run a server in its own process group until it exits or this process is stopped.

    Ctrl-C, SIGTERM and SIGHUP stop the whole group (the server and any workers it started):
    SIGTERM first, SIGKILL after ``grace_s``; nothing is left behind.
    """
    import signal
    import subprocess

    class Stopped(Exception):
        pass

    def on_signal(signum, frame) -> None:
        raise Stopped  # unwinds the wait below; the group is stopped outside the handler

    server = subprocess.Popen(command, env=env, start_new_session=True)
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, on_signal)
    try:
        return server.wait()
    except (KeyboardInterrupt, Stopped):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(server.pid, signal.SIGKILL)
            server.wait()
        return 0


def cmd_export(args: argparse.Namespace) -> int:
    from swarmcomm.analysis import (
        final_performance,
        final_values,
        learning_curves,
        metric_histories,
        sweep_runs,
    )
    from swarmcomm.analysis.figures import save_panels
    from swarmcomm.runs.tracking import open_store

    client = open_store(args.tracking_uri)
    sweep = resolved(client, args.experiment, args.sweep, args.seeds, args.budget)
    runs = sweep_runs(client, sweep)
    histories = metric_histories(client, list(runs["run_id"].dropna()))
    curves = learning_curves(runs, histories, x=args.x)
    if curves.empty:
        raise ValueError(
            f"sweep {args.sweep!r} has no recorded runs yet: run "
            f"`platform sweep {args.sweep}` first"
        )
    out = Path(args.out) if args.out else results_dir() / "exports"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in args.format:
        if fmt == "csv":
            curves.to_csv(out / f"{sweep.name}-curves.csv", index=False)
            finals = final_performance(final_values(runs, histories))
            finals.to_csv(out / f"{sweep.name}-final.csv", index=False)
            written += [out / f"{sweep.name}-curves.csv", out / f"{sweep.name}-final.csv"]
        else:
            written.append(save_panels(curves, out / f"{sweep.name}.{fmt}", args.x))
    for path in written:
        print(path)
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from swarmcomm.runs.registry import list_sweeps, load_sweep, unique_cells

    sweeps = list_sweeps()
    tasks, protocols = available_tasks(), available_protocols()
    width = max(len(name) for name in [*tasks, *protocols, *sweeps])
    print("tasks:")
    for name, task in tasks.items():
        print(f"  {name:{width}s}  {task.description}")
        for metric in task.metrics:
            direction = "higher is better" if metric.higher_is_better else "lower is better"
            print(f"  {'':{width}s}    metric {metric.name}: {metric.description} ({direction})")
    print("protocols:")
    for name, protocol in protocols.items():
        print(f"  {name:{width}s}  {protocol.description}")
    print("sweeps:")
    for name in sweeps:
        sweep = load_sweep(name)
        print(f"  {name:{width}s}  {len(unique_cells(sweep)):3d} cells  {sweep.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="platform", description=__doc__)
    tasks, protocols = sorted(available_tasks()), list(available_protocols())
    controllers = ["random", *SCRIPTED_CONTROLLERS]
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="write a GIF of one episode to results/")
    demo.add_argument("--task", default="edge", choices=tasks)
    demo.add_argument("--protocol", choices=protocols, help="default: the task's own")
    demo.add_argument("--history", type=int, default=2)
    demo.add_argument("--agents", type=int, default=10)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--steps", type=int, default=500, help="control steps (0.1 s each)")
    demo.add_argument("--every", type=int, default=5, help="render every k-th step")
    demo.add_argument("--fps", type=int, default=10)
    demo.add_argument("--size", type=int, default=360, help="frame side in pixels")
    demo.add_argument("--out", default=None, help="GIF path (default: results/demo-*.gif)")
    demo.add_argument(
        "--checkpoint", metavar="PATH", help="a policy file: drive the robots with its mean actions"
    )
    demo.add_argument("--run", metavar="RUN_ID", help="a run's final policy, read from the store")
    demo.add_argument("--tracking-uri", help="with --run (default: results/mlflow.db)")
    demo.add_argument(
        "--controller",
        choices=controllers,
        default="random",
        help="without --checkpoint: smooth random commands, or a scripted controller "
        "(chain: the link task's chain builder)",
    )
    demo.set_defaults(func=cmd_demo)

    listing = sub.add_parser("list", help="show the tasks and protocols")
    listing.set_defaults(func=cmd_list)

    train = sub.add_parser("train", help="train a shared TRPO policy, tracked in MLflow")
    train.add_argument("--task", choices=tasks)
    train.add_argument("--protocol", choices=protocols)
    train.add_argument("--history", type=int)
    train.add_argument("--seed", type=int)
    train.add_argument("--iterations", type=int)
    train.add_argument("--episodes-per-iter", type=int)
    train.add_argument("--n-envs", type=int)
    train.add_argument(
        "--budget",
        choices=["smoke", "quick", "paper"],
        help="iterations and batch profile (flags override it)",
    )
    train.add_argument("--tracking-uri", help="MLflow tracking URI (default: results/mlflow.db)")
    train.add_argument("--experiment", default="swarmcomm", help="MLflow experiment name")
    train.add_argument("--resume", metavar="RUN_ID", help="continue a run from its checkpoint")
    add_placement_arguments(train)
    train.set_defaults(func=cmd_train)

    sweep = sub.add_parser("sweep", help="train every cell of a named sweep (resumable)")
    sweep.add_argument("name")
    sweep.add_argument("--workers", type=int, help="parallel cells (default: cores)")
    sweep.add_argument("--backend", choices=["local", "ray"], default="local")
    sweep.add_argument("--ray-address", help="an existing Ray cluster (default: a local Ray)")
    sweep.add_argument("--seeds", type=int, help="seeds per variant (default: the file's)")
    sweep.add_argument("--budget", choices=["smoke", "quick", "paper"])
    sweep.add_argument("--retries", type=int, default=2, help="reruns of a failed cell")
    sweep.add_argument("--dry-run", action="store_true", help="list the cells, train nothing")
    sweep.add_argument("--tracking-uri")
    sweep.add_argument("--experiment", default="sweeps")
    add_placement_arguments(sweep, gpus_per_cell=True)
    sweep.set_defaults(func=cmd_sweep)

    status = sub.add_parser("status", help="the state of every cell of a sweep")
    status.add_argument("name")
    status.add_argument("--seeds", type=int)
    status.add_argument("--budget", choices=["smoke", "quick", "paper"])
    status.add_argument("--tracking-uri")
    status.add_argument("--experiment", default="sweeps")
    status.set_defaults(func=cmd_status)

    tune = sub.add_parser("tune", help="Optuna over the TRPO hyperparameters")
    tune.add_argument("task", choices=tasks)
    tune.add_argument("--protocol", required=True, choices=protocols)
    tune.add_argument("--history", type=int, default=2)
    tune.add_argument("--trials", type=int, default=20)
    tune.add_argument(
        "--storage", help="Optuna storage URL or journal file (default: results/optuna-journal.log)"
    )
    tune.add_argument("--workers", type=int, default=1)
    tune.add_argument("--study", help="study name (default: TASK-PROTOCOL-hH-BUDGET)")
    tune.add_argument("--budget", choices=["smoke", "quick", "paper"], default="quick")
    tune.add_argument(
        "--export", metavar="FILE", help="write the best parameters as an experiment file"
    )
    tune.add_argument("--tracking-uri")
    tune.add_argument(
        "--device", type=device_name, help="where trials learn (default: auto = CUDA if any)"
    )
    tune.set_defaults(func=cmd_tune)

    ui = sub.add_parser("ui", help="the MLflow UI on the results store")
    ui.add_argument("--port", type=int, default=5000)
    ui.add_argument("--host", default="127.0.0.1", help="bind address (default: loopback only)")
    ui.add_argument("--tracking-uri")
    ui.set_defaults(func=cmd_ui)

    dashboard = sub.add_parser("dashboard", help="the Streamlit results dashboard")
    dashboard.add_argument("--port", type=int, default=8501)
    dashboard.add_argument("--host", default="127.0.0.1", help="bind address (default: loopback)")
    dashboard.add_argument("--tracking-uri")
    dashboard.set_defaults(func=cmd_dashboard)

    export = sub.add_parser("export", help="paper-style figures and aggregated curves of a sweep")
    export.add_argument("sweep")
    export.add_argument(
        "--format", nargs="+", choices=["png", "svg", "csv"], default=["png", "csv"]
    )
    export.add_argument("--x", choices=["iteration", "env_steps"], default="iteration")
    export.add_argument("--out", help="folder (default: results/exports)")
    export.add_argument("--seeds", type=int)
    export.add_argument("--budget", choices=["smoke", "quick", "paper"])
    export.add_argument("--tracking-uri")
    export.add_argument("--experiment", default="sweeps")
    export.set_defaults(func=cmd_export)

    evaluate = sub.add_parser(
        "evaluate", help="a trained policy, a policy file or a baseline controller on swarm sizes"
    )
    evaluate.add_argument("run_id", nargs="?", help="a run's final policy (logged to the run)")
    evaluate.add_argument("--checkpoint", metavar="PATH", help="a policy file instead of a run")
    evaluate.add_argument(
        "--controller",
        choices=controllers,
        help="a baseline instead: uniformly random commands, or a scripted controller "
        "(chain: the link task's chain builder)",
    )
    evaluate.add_argument("--task", default="link", choices=tasks, help="for --controller")
    evaluate.add_argument("--protocol", choices=protocols, help="for --controller")
    evaluate.add_argument("--agents", default="5,10,20,40", help="comma-separated swarm sizes")
    evaluate.add_argument("--episodes", type=int, default=10)
    evaluate.add_argument("--seed", type=int, default=12345, help="placements of the episodes")
    evaluate.add_argument("--tracking-uri")

    archive = sub.add_parser(
        "archive", help="write finished runs as portable files, one per run key"
    )
    archive.add_argument("sweeps", nargs="*", metavar="SWEEP", help="every finished cell of these")
    archive.add_argument("--run", action="append", default=[], metavar="RUN_ID", help="repeatable")
    archive.add_argument("--out", required=True, help="archive folder, e.g. results/reference")
    archive.add_argument(
        "--unfinished",
        action="store_true",
        help="also snapshot the sweeps' unfinished cells (unfinished/RUN_KEY.zip, their last "
        "checkpoint), so that a sweep on another machine resumes them",
    )
    archive.add_argument("--seeds", type=int, help="only the invocations with these seeds")
    archive.add_argument("--budget", choices=["smoke", "quick", "paper"])
    archive.add_argument("--tracking-uri")
    archive.add_argument("--experiment", default="sweeps")
    archive.set_defaults(func=cmd_archive)

    importing = sub.add_parser("import", help="recreate archived runs in the store (idempotent)")
    importing.add_argument("source", metavar="DIR", help="an archive folder (or one run file)")
    importing.add_argument("--tracking-uri")
    importing.set_defaults(func=cmd_import)

    export_pol = sub.add_parser(
        "export-policy", help="write a run's final policy to a small file (+ a JSON description)"
    )
    export_pol.add_argument("run_id")
    export_pol.add_argument("--out", required=True, help="e.g. results/policies/link-2dsp.pt")
    export_pol.add_argument("--tracking-uri")
    export_pol.set_defaults(func=cmd_export_policy)
    evaluate.set_defaults(func=cmd_evaluate)

    reproduce = sub.add_parser(
        "reproduce", help="the paper's grid: sweeps, swarm-size evaluations, figures, report"
    )
    reproduce.add_argument("--budget", choices=["smoke", "quick", "paper"], default="quick")
    reproduce.add_argument("--seeds", type=int, default=8, help="seeds per variant")
    reproduce.add_argument("--workers", type=int, help="parallel cells (default: cores)")
    reproduce.add_argument("--backend", choices=["local", "ray"], default="local")
    reproduce.add_argument("--ray-address")
    reproduce.add_argument("--agents", default="5,10,20,40", help="swarm sizes to evaluate")
    reproduce.add_argument("--episodes", type=int, default=10, help="episodes per swarm size")
    reproduce.add_argument("--report", default="REPRODUCTION.md", help="the report to rewrite")
    reproduce.add_argument("--figures", help="folder (default: results/figures)")
    reproduce.add_argument(
        "--no-train", action="store_true", help="write up what the store holds; train nothing"
    )
    reproduce.add_argument(
        "--supplement",
        action="append",
        default=[],
        metavar="SWEEP",
        help="also train and report this sweep, at its file's settings (repeatable)",
    )
    reproduce.add_argument("--retries", type=int, default=2)
    reproduce.add_argument(
        "--force",
        action="store_true",
        help="rewrite results even from a store with fewer finished runs than the report shows",
    )
    reproduce.add_argument("--tracking-uri")
    reproduce.add_argument("--experiment", default="sweeps")
    add_placement_arguments(reproduce, gpus_per_cell=True)
    reproduce.set_defaults(func=cmd_reproduce)
    return parser


def add_placement_arguments(parser: argparse.ArgumentParser, gpus_per_cell: bool = False) -> None:
    """``--device`` and ``--rollout-device`` (and, for sweeps, ``--gpus-per-cell``)."""
    parser.add_argument(
        "--device",
        type=device_name,
        help="where the update learns: auto (CUDA if available; the default), cpu, cuda, cuda:N",
    )
    parser.add_argument(
        "--rollout-device",
        type=device_name,
        help="where the policy acts during collection (default: cpu; see benchmarks/)",
    )
    if gpus_per_cell:
        parser.add_argument(
            "--gpus-per-cell",
            type=float,
            default=0.0,
            help="with --backend ray: the share of a GPU each cell asks for, e.g. 0.25",
        )


def device_name(text: str) -> str:
    from swarmcomm.learn.devices import check_device_name

    try:
        check_device_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()  # loads the installed plugins: their tasks are choices
    except PluginError as error:
        print(f"platform: error: {error}", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    for name in (
        "steps",
        "every",
        "fps",
        "size",
        "history",
        "iterations",
        "episodes_per_iter",
        "n_envs",
        "episodes",
        "seeds",
    ):
        value = getattr(args, name, None)
        if isinstance(value, int) and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    if getattr(args, "retries", 0) < 0:
        parser.error("--retries must be >= 0")
    try:
        return args.func(args)
    except (ValueError, PluginError) as error:
        print(f"platform {args.command}: error: {error}", file=sys.stderr)
        return 2
    except SignalStop as stop:
        print(f"platform {args.command}: {stop}; {stop.hint}", file=sys.stderr)
        return stop.exit_code


if __name__ == "__main__":
    sys.exit(main())
