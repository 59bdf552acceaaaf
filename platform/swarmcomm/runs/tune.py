"""Optuna over the TRPO hyperparameters, with median pruning on intermediate returns.

Each trial is one training run recorded in MLflow as a child of the study's own run. The study
lives in an Optuna storage (default: a journal file under results/, safe for several local
worker processes; or any RDB URL such as ``postgresql://...`` for a cluster), so a study with the
same name resumes where it stopped.
"""

import contextlib
import multiprocessing
import os
from pathlib import Path

import numpy as np
import optuna
from optuna.storages.journal import JournalFileBackend, JournalStorage
from scipy.stats import trim_mean

from swarmcomm.learn import TrainConfig, budget
from swarmcomm.runs import stopping
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.paths import results_dir
from swarmcomm.runs.tracking import experiment_id, open_store

TUNE_EXPERIMENT = "tuning"
STUDY_SEED = 0  # each worker's TPE sampler is seeded from it, its worker index and the resume


def worker_seed(worker: int, trials_before: int, study_seed: int = STUDY_SEED) -> int:
    """A sampler seed of its own per worker and per invocation of a study.

    Workers with one shared seed propose the same trials (TPE's random start draws the same
    points), and so does a resumed study; the number of trials the study held when this
    invocation started tells invocations apart. (Only a grid sampler would need one seed shared
    by all workers; TPE does not.)
    """
    return int(np.random.SeedSequence([study_seed, trials_before, worker]).generate_state(1)[0])


def default_storage() -> str:
    return str(results_dir() / "optuna-journal.log")


def open_storage(storage: str | None):
    """An Optuna storage: an RDB URL as is, otherwise a journal file path."""
    target = storage or default_storage()
    if "://" in target:
        return target
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    return JournalStorage(JournalFileBackend(target))


def locate_study(name: str, storage: str | None) -> tuple[str, int]:
    """The storage (URL or journal file path, as optuna-dashboard takes it) that holds the study
    ``name``, and the study's id there; a one-line ``ValueError`` when it holds no such study."""
    target = storage or default_storage()
    if "://" not in target and not Path(target).is_file():
        raise ValueError(f"no Optuna journal at {target} (run `platform tune` first, or --storage)")
    opened = optuna.storages.get_storage(open_storage(target))
    try:
        return target, opened.get_study_id_from_name(name)
    except KeyError:
        names = sorted(s.study_name for s in opened.get_all_studies())
        known = ", ".join(names) if names else "none"
        raise ValueError(f"no study {name!r} in {target} (studies there: {known})") from None


def suggest(trial: optuna.Trial) -> dict:
    """The search space: TRPO step size, discounting, value learning rate, batch, widths."""
    episodes = trial.suggest_categorical("episodes_per_iter", [8, 16, 32])
    return {
        "max_kl": trial.suggest_float("max_kl", 1e-3, 5e-2, log=True),
        "gamma": trial.suggest_float("gamma", 0.95, 0.999),
        "gae_lambda": trial.suggest_float("gae_lambda", 0.9, 1.0),
        "value_lr": trial.suggest_float("value_lr", 1e-4, 1e-2, log=True),
        "episodes_per_iter": episodes,
        "n_envs": min(episodes, 16),
        "pair_hidden": trial.suggest_categorical("pair_hidden", [64, 128, 256]),
        "head_hidden": trial.suggest_categorical("head_hidden", [32, 64, 128]),
    }


class Pruned(runs_train.StopTraining):
    """Raised from the progress callback to stop a trial that the pruner gave up on."""


SCORE_TAIL = 3  # a seed's score: the mean return of its last this many iterations


def aggregate(values: list[float]) -> float:
    """The score of several seeds: their interquartile mean (the mean of the middle half, as
    rliable's IQM: `scipy.stats.trim_mean` at 25 %; the plain mean for fewer than 4 seeds)."""
    return float(trim_mean(values, 0.25))


def _objective(
    base: dict, tracking_uri: str, study_name: str, parent_run_id: str, seeds_per_trial: int
):
    """A trial: its suggested config trained on seeds 0..K-1 in lockstep (the same seeds for
    every trial, so trials differ by their parameters alone). Each round reports the IQM of the
    seeds' current returns, which the pruner judges; the score is the IQM of the seeds'
    last-3-iteration means. Each seed's run carries the trial's number and seed; the trial
    lists its runs (user attribute ``mlflow_run_ids``)."""

    def objective(trial: optuna.Trial) -> float:
        config = TrainConfig().with_overrides(**{**base, **suggest(trial)})
        configs = [config.with_overrides(seed=seed) for seed in range(seeds_per_trial)]
        curves: list[list[float]] = [[] for _ in configs]

        def each_round(iteration: int, metrics: list[dict[str, float]]) -> None:
            for curve, row in zip(curves, metrics, strict=True):
                curve.append(row["return_mean"])
            trial.report(aggregate([m["return_mean"] for m in metrics]), iteration)
            if trial.should_prune():
                raise Pruned(f"pruned at iteration {iteration}")

        tags = [
            {
                "kind": "trial",
                "study": study_name,
                "trial": str(trial.number),
                "trial_seed": str(config.seed),
                "mlflow.parentRunId": parent_run_id,
            }
            for config in configs
        ]

        def on_start(run_ids: list[str]) -> None:
            trial.set_user_attr("mlflow_run_ids", run_ids)

        try:
            runs_train.train_together(
                configs, tracking_uri, TUNE_EXPERIMENT, tags, each_round, on_start
            )
        except Pruned:
            raise optuna.TrialPruned() from None
        finals = [float(np.mean(curve[-SCORE_TAIL:])) for curve in curves]
        trial.set_user_attr("seed_scores", finals)
        return aggregate(finals)

    return objective


def _study_parent_run(client, study_name: str) -> str:
    exp = experiment_id(client, TUNE_EXPERIMENT)
    found = client.search_runs(
        [exp], filter_string=f"tags.kind = 'study' and tags.study = '{study_name}'"
    )
    if found:
        return found[0].info.run_id
    return client.create_run(
        exp, run_name=f"study-{study_name}", tags={"kind": "study", "study": study_name}
    ).info.run_id


def _work(
    storage: str | None,
    study_name: str,
    trials: int,
    base: dict,
    tracking_uri: str,
    parent: str,
    seed: int,
    seeds_per_trial: int = 1,
) -> None:
    study = optuna.load_study(
        study_name=study_name,
        storage=open_storage(storage),
        sampler=optuna.samplers.TPESampler(seed=seed),
        pruner=_pruner(),
    )
    study.optimize(
        _objective(base, tracking_uri, study_name, parent, seeds_per_trial),
        n_trials=trials,
        catch=(FloatingPointError,),
    )


def _work_in_processes(args: list[tuple]) -> None:
    """`_work` in one process per argument tuple; a signal to this process stops them all at
    their current trial (raises `stopping.SignalStop`)."""
    context = multiprocessing.get_context("spawn")
    processes = [context.Process(target=_signalled_work, args=a) for a in args]

    def kill_all(signum: int) -> None:
        for process in processes:
            process.kill()
        os._exit(128 + signum)

    with stopping.handling(at_second=kill_all):
        for process in processes:
            process.start()
        forwarded = False
        while any(process.is_alive() for process in processes):
            if stopping.requested() and not forwarded:
                for process in processes:
                    process.terminate()  # SIGTERM: the worker stops its trial cleanly
                forwarded = True
            for process in processes:
                process.join(timeout=0.2)
        if stopping.requested():
            raise stopping.SignalStop(stopping.requested())


def _signalled_work(*args) -> None:
    stopping.install(at_second=stopping.ignore)  # Ctrl-C and the parent's SIGTERM: one stop
    with contextlib.suppress(stopping.SignalStop):
        _work(*args)


def _pruner() -> optuna.pruners.BasePruner:
    return optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=1)


def tune(
    task: str,
    protocol: str,
    history: int,
    trials: int,
    storage: str | None = None,
    workers: int = 1,
    study_name: str | None = None,
    budget_name: str = "quick",
    tracking_uri: str | None = None,
    device: str | None = None,
    seeds_per_trial: int = 1,
) -> optuna.Study:
    """Run ``trials`` more trials of the study (created or resumed), over ``workers`` processes
    (``device``: where they learn, default auto); each trial trains ``seeds_per_trial`` seeds
    and scores their IQM (`_objective`)."""
    if seeds_per_trial < 1:
        raise ValueError(f"seeds per trial: at least 1, not {seeds_per_trial}")
    base = {**budget(budget_name), "task": task, "protocol": protocol, "history": history}
    if device is not None:
        base["device"] = device
    TrainConfig().with_overrides(**base)  # validate before anything starts
    name = study_name or f"{task}-{protocol}-h{history}-{budget_name}"
    client = open_store(tracking_uri)  # creates the MLflow store once, before the workers
    parent = _study_parent_run(client, name)
    study = optuna.create_study(
        study_name=name,
        storage=open_storage(storage),
        direction="maximize",
        pruner=_pruner(),
        load_if_exists=True,
    )
    before = len(study.trials)
    seeds = _seeds_of_study(study, seeds_per_trial)
    shares = [trials // workers + (1 if i < trials % workers else 0) for i in range(workers)]
    args = [
        (storage, name, share, base, client.tracking_uri, parent, worker_seed(i, before), seeds)
        for i, share in enumerate(shares)
        if share
    ]
    try:
        if len(args) == 1:
            with stopping.handling():
                _work(*args[0])
        else:
            _work_in_processes(args)
    except stopping.SignalStop:
        client.set_terminated(parent, "KILLED")
        raise
    client.set_terminated(parent, "FINISHED")
    return optuna.load_study(study_name=name, storage=open_storage(storage))


def _seeds_of_study(study: optuna.Study, seeds_per_trial: int) -> int:
    """A study's trials all score the same number of seeds: a resumed study keeps its own."""
    recorded = study.user_attrs.get("seeds_per_trial", 1 if study.trials else None)
    if recorded is None:
        study.set_user_attr("seeds_per_trial", seeds_per_trial)
    elif recorded != seeds_per_trial:
        raise ValueError(
            f"study {study.study_name!r} scores {recorded} seed(s) per trial, not "
            f"{seeds_per_trial}: resume it with --seeds-per-trial {recorded}, or name a new one"
        )
    return seeds_per_trial


def export_best(
    study: optuna.Study, path: Path, task: str, protocol: str, history: int, budget_name: str
) -> Path:
    """Write the best trial's parameters as an experiment file (a one-cell grid)."""
    params = suggest(optuna.trial.FixedTrial(study.best_trial.params))
    lines = [
        f"# Best parameters of Optuna study {study.study_name!r} "
        f"(trial {study.best_trial.number}, value {study.best_value:.1f}).",
        f'description = "{task}/{protocol}/history {history} with tuned TRPO hyperparameters"',
        f'budget = "{budget_name}"',
        "seeds = 8",
        "",
        "[grid]",
        f'task = ["{task}"]',
        f'protocol = ["{protocol}"]',
        f"history = [{history}]",
        "",
        "[overrides]",
        *[f"{key} = {value!r}" for key, value in params.items()],
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
