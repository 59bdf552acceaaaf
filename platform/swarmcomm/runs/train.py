"""One training run end to end: a Trainer driven to its budget, recorded in MLflow."""

import contextlib
import traceback
from collections.abc import Callable, Iterator

from mlflow.tracking import MlflowClient

from swarmcomm.learn import TrainConfig, Trainer, evaluate_policy, load_policy
from swarmcomm.learn.devices import cpu_tags, describe_device, require_kernel_paths
from swarmcomm.learn.trainer import planned_backend
from swarmcomm.runs import stopping
from swarmcomm.runs.cell_states import CONTINUED_FROM_TAG
from swarmcomm.runs.registry import run_key
from swarmcomm.runs.tracking import (
    DEFAULT_EXPERIMENT,
    EVALUATION_PREFIX,
    RunRecorder,
    copy_metric_history,
    load_checkpoint,
    open_store,
)

Progress = Callable[[int, int, dict[str, float]], None]
UPDATE_PARAM = "update_backend_used"
"""The param naming the update backend that trained the run (``fast`` or ``autograd``)."""
UPDATE_REASON_TAG = "update_backend_reason"


class StopTraining(Exception):
    """Raised by a progress callback to end a run early on purpose (e.g. a pruned trial)."""


def run_name(config: TrainConfig) -> str:
    return f"{config.task}-{config.protocol}-h{config.history}-s{config.seed}"


def train(
    config: TrainConfig,
    tracking_uri: str | None = None,
    experiment: str = DEFAULT_EXPERIMENT,
    progress: Progress | None = None,
    tags: dict[str, str] | None = None,
    on_start: Callable[[str], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> str:
    """Train from scratch; returns the MLflow run id (also given to ``on_start`` at once).

    A configuration the chosen update backend cannot train (``update_backend = "fast"`` on a
    network the accelerators do not support) raises `Unsupported` before any run is recorded.
    """
    planned_backend(config)
    require_kernel_paths(config.kernel_paths)
    recorder = _start_run(open_store(tracking_uri), config, experiment, tags or {}, on_start)
    _drive(lambda: Trainer(config), recorder, [], progress, log=log)
    return recorder.run_id


def _start_run(
    client: MlflowClient,
    config: TrainConfig,
    experiment: str,
    tags: dict[str, str],
    on_start: Callable[[str], None] | None,
) -> RunRecorder:
    all_tags = {"run_key": run_key(config), **tags}
    name = all_tags.get("mlflow.runName", run_name(config))  # a sweep's cell names its own
    recorder = RunRecorder.start(client, experiment, config.to_dict(), name, all_tags)
    if on_start:
        on_start(recorder.run_id)
    return recorder


def continue_run(
    source_run_id: str,
    config: TrainConfig,
    tracking_uri: str | None = None,
    experiment: str = DEFAULT_EXPERIMENT,
    progress: Progress | None = None,
    tags: dict[str, str] | None = None,
    on_start: Callable[[str], None] | None = None,
) -> str:
    """Train ``config`` in a new run from the final checkpoint of a finished run of the same
    config with fewer iterations; returns the new run's id.

    Training does not depend on the number of iterations, and a checkpoint holds everything
    training needs (networks, optimizer, random states), so this trains exactly what training
    ``config`` from scratch would (where the source was trained by code that computes the same
    floats), at the cost of the iterations beyond the source's. The new run starts with the
    source's per-iteration history (not its evaluations, which are the shorter run's) and
    records the source in its ``continued_from`` tag.
    """
    require_kernel_paths(config.kernel_paths)
    client = open_store(tracking_uri)
    state = load_checkpoint(client, source_run_id)
    if "value" not in state:
        raise ValueError(
            f"run {source_run_id} holds its final policy only (imported from an archive): "
            "it cannot be continued"
        )
    through = int(state["iteration"])
    origin = {CONTINUED_FROM_TAG: source_run_id, "resumed_from_iteration": str(through)}
    recorder = _start_run(client, config, experiment, {**(tags or {}), **origin}, on_start)
    copy_metric_history(
        client, source_run_id, recorder.run_id, through, skip_prefix=EVALUATION_PREFIX
    )

    def restored() -> Trainer:
        trainer = Trainer(config)
        trainer.load_state_dict(state)
        return trainer

    _drive(restored, recorder, list(state.get("curve", [])), progress, logged_through=through)
    return recorder.run_id


def resume(
    run_id: str,
    tracking_uri: str | None = None,
    iterations: int | None = None,
    progress: Progress | None = None,
    device: str = "auto",
    rollout_device: str = "cpu",
    log: Callable[[str], None] | None = None,
) -> str:
    """Continue a run from its last checkpoint, in the same MLflow run.

    ``iterations`` raises the run's total number of iterations (default: the configured one).
    ``device`` and ``rollout_device`` say where it continues, whatever device it began on.
    """
    client = open_store(tracking_uri)
    state = load_checkpoint(client, run_id)
    if "value" not in state:
        raise ValueError(
            f"run {run_id} holds its final policy only (imported from an archive), not the "
            "value network and optimizer state that training needs: it cannot be resumed"
        )
    config = TrainConfig.from_dict(state["config"]).with_overrides(
        iterations=iterations, device=device, rollout_device=rollout_device
    )
    require_kernel_paths(config.kernel_paths)
    recorder = RunRecorder(client, run_id)
    client.update_run(run_id, status="RUNNING")
    recorder.set_tags({"resumed_from_iteration": str(state["iteration"])})
    # Iterations after the checkpoint may have been logged before the run stopped; they are
    # trained again from the checkpoint's random state, to the same values, but logged once.
    history = client.get_metric_history(run_id, "return_mean")
    logged_through = max((m.step for m in history), default=0)

    def restored() -> Trainer:
        trainer = Trainer(config)
        trainer.load_state_dict(state)
        return trainer

    _drive(restored, recorder, list(state.get("curve", [])), progress, logged_through, log)
    return run_id


def train_together(
    configs: list[TrainConfig],
    tracking_uri: str | None,
    experiment: str,
    tags: list[dict[str, str]],
    each_round: Callable[[int, list[dict[str, float]]], None],
    on_start: Callable[[list[str]], None] | None = None,
) -> list[str]:
    """Train several configs (seeds of one setting, say) in lockstep, one run each; returns
    their run ids.

    Every round runs one iteration of each, then calls ``each_round(iteration, metrics)`` with
    the round's metrics of every run (in ``configs`` order); it may raise `StopTraining` to end
    them all, KILLED (a pruned trial). Runs with fewer iterations drop out when done.
    ``on_start`` gets the run ids once every run is recorded.
    """
    client = open_store(tracking_uri)
    for config in configs:
        planned_backend(config)
        require_kernel_paths(config.kernel_paths)
    recorders = [
        _start_run(client, config, experiment, run_tags, None)
        for config, run_tags in zip(configs, tags, strict=True)
    ]
    if on_start:
        on_start([recorder.run_id for recorder in recorders])
    drives = [
        _driving(lambda c=config: Trainer(c), recorder, [], None)
        for config, recorder in zip(configs, recorders, strict=True)
    ]
    live = list(drives)
    iteration = 0
    while live:
        iteration += 1
        metrics = []
        try:
            for drive in list(live):
                try:
                    metrics.append(next(drive))
                except StopIteration:
                    live.remove(drive)
            if metrics:
                each_round(iteration, metrics)
        except BaseException as error:  # a pruned round, or one run's failure: end the others
            why = error if isinstance(error, StopTraining) else f"a run beside it failed: {error}"
            for drive in live:
                with contextlib.suppress(StopTraining, StopIteration, ValueError):
                    drive.throw(StopTraining(str(why)))
            raise
    return [recorder.run_id for recorder in recorders]


def _drive(
    make_trainer: Callable[[], Trainer],
    recorder: RunRecorder,
    curve: list[dict],
    progress: Progress | None,
    logged_through: int = 0,
    log: Callable[[str], None] | None = None,
) -> None:
    """Iterate to the configured budget; on any error the run ends FAILED with the reason.

    ``logged_through``: iterations up to this one are in the store already (not logged again).
    ``log`` receives a line saying which update backend trains the run, and why.
    """
    for _ in _driving(make_trainer, recorder, curve, progress, logged_through, log):
        pass


def _driving(
    make_trainer: Callable[[], Trainer],
    recorder: RunRecorder,
    curve: list[dict],
    progress: Progress | None,
    logged_through: int = 0,
    log: Callable[[str], None] | None = None,
) -> Iterator[dict[str, float]]:
    """`_drive` one iteration at a time: yields each iteration's metrics once they are logged
    (and checkpointed); `StopTraining` thrown into it ends the run KILLED."""
    try:
        trainer = make_trainer()
        trainer.stop_point = stopping.check  # a signal stops an iteration at its next safe point
        config = trainer.config
        recorder.set_tags(
            {
                "device": describe_device(trainer.device),
                "rollout_device": describe_device(trainer.rollout_device),
                UPDATE_REASON_TAG: trainer.backend_reason,
                **cpu_tags(),  # of the sitting that trains it now
            }
        )
        recorder.log_params({UPDATE_PARAM: trainer.backend.name})
        if log:
            log(f"update backend: {trainer.backend_reason}")
        while trainer.iteration < config.iterations:
            metrics = trainer.iterate()
            if trainer.iteration > logged_through:
                recorder.log_metrics(metrics, step=trainer.iteration)
            recorder.set_tags({"iteration": str(trainer.iteration)})
            curve.append({"iteration": trainer.iteration, **metrics})
            if progress:
                progress(trainer.iteration, config.iterations, metrics)
            last = trainer.iteration == config.iterations
            if last or trainer.iteration % config.checkpoint_every == 0:
                recorder.log_checkpoint({**trainer.state_dict(), "curve": curve}, trainer.iteration)
            stopping.check()  # a signal during the writes above stops it here
            yield metrics
        recorder.log_csv(curve, "curve.csv")
    except stopping.SignalStop as error:
        recorder.set_tags(
            {
                stopping.STOPPED_BY_TAG: error.name,
                "stop_reason": f"{error}; it continues from its last checkpoint when resumed",
            }
        )
        recorder.finish("KILLED")
        raise
    except StopTraining as error:
        recorder.set_tags({"stop_reason": str(error)})
        recorder.finish("KILLED")
        raise
    except GeneratorExit:  # abandoned unfinished (`train_together` ends its runs first)
        recorder.set_tags({"stop_reason": "abandoned before its last iteration"})
        recorder.finish("KILLED")
        raise
    except BaseException as error:
        reason = f"{type(error).__name__}: {error}"
        recorder.set_tags({"failure_reason": reason[:5000]})
        recorder.log_json({"traceback": traceback.format_exc()}, "failure.json")
        recorder.finish("KILLED" if isinstance(error, KeyboardInterrupt) else "FAILED")
        raise
    recorder.finish("FINISHED")


def evaluate_run(
    run_id: str,
    agents: list[int],
    episodes: int,
    tracking_uri: str | None = None,
    seed: int = 12345,
) -> list[dict[str, float]]:
    """Evaluate a run's final policy (mean actions) on several swarm sizes; logs the table."""
    client = open_store(tracking_uri)
    config, policy = load_policy(load_checkpoint(client, run_id))
    rows = [evaluate_policy(policy, config, n, episodes, seed) for n in agents]
    recorder = RunRecorder(client, run_id)
    for row in rows:
        n = int(row["agents"])
        recorder.log_metrics(
            {f"{EVALUATION_PREFIX}{k}_n{n}": v for k, v in row.items() if k != "agents"},
            step=config.iterations,
        )
    recorder.log_json({"episodes": episodes, "seed": seed, "rows": rows}, "evaluation.json")
    return rows
