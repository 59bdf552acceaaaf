"""Claims: which sweep process trains a cell, agreed through the tracking store alone.

Any number of ``platform sweep`` processes (launchers) may drive the same or overlapping sweeps
on one store: the sqlite file of one host, or an MLflow server several hosts share. A launcher
trains only the cells it has claimed, so every cell is trained once and the launchers split the
grid between them.

MLflow has no compare-and-set, so a claim is a run of its own, in the experiment
``EXPERIMENT-claims``: tags ``kind = claim``, ``run_key``, the launcher (a random id, its host
and process id) and a heartbeat; it is RUNNING while held. A launcher

1. **stakes** a claim on a cell the store shows pending, failed or dead, and that no other live
   launcher claims;
2. **reads** the key's live claims (RUNNING, and the launcher alive: `liveness.holder_alive`):
   - when its claim is the only one, it has **won**: it marks the claim won, reads the cell's
     state again and trains it (or releases the claim at once if the cell was finished or
     taken up meanwhile);
   - when another live claim is won, or older (start time, then run id), it **withdraws** (its
     claim ends KILLED) and may stake again at a later poll if the cell is still free;
   - otherwise it keeps its claim and reads again at its next poll;
3. **releases** a won claim (FINISHED) only after the cell's run has ended: FINISHED, or
   FAILED / KILLED with its attempt counted.

Why no cell is trained twice. Say launchers A and B both win one key, A's winning read first.
A staked before that read, so before B's winning read, which showed B's claim alone: A's claim
had ended by then, and A releases only after the cell's run has ended. So B's second read of
the cell's state shows that end: FINISHED, and B trains nothing; or FAILED / KILLED, and B
resumes it as the retry it is. This needs a store in which every write is seen by every later
read (sqlite; an MLflow server over one database), and a live launcher never taken for dead
(its heartbeat is refreshed every `heartbeat_every_s`, an eighth of `stale_after_s`); should one be,
the second read still refuses a cell whose run has a fresh heartbeat.

Why it ends. Of a key's live claims none is won before one is alone; the oldest is never
withdrawn for another, and every other claimer withdraws once a read shows it, so the oldest is
soon alone and wins.
"""

import contextlib
import time
import uuid
from dataclasses import dataclass

from mlflow.entities import Run
from mlflow.tracking import MlflowClient

from swarmcomm.runs.liveness import (
    HEARTBEAT_TAG,
    heartbeat_every_s,
    holder_alive,
    holder_name,
    holder_tags,
)
from swarmcomm.runs.tracking import experiment_id, search_all

LAUNCHER_TAG = "launcher"
WON_TAG = "claim_won"
OUTCOME_TAG = "claim_outcome"  # how a claim ended: released | withdrawn | not needed | dead


def claims_experiment(experiment: str) -> str:
    """The experiment that holds the claims on the cells of ``experiment``."""
    return f"{experiment}-claims"


@dataclass(frozen=True)
class Claim:
    """One launcher's claim on one cell."""

    run_id: str
    key: str
    launcher: str
    holder: str  # "HOST pid PID" of the launcher
    start_time: int  # ms since the epoch
    won: bool

    @property
    def order(self) -> tuple[int, str]:
        """Older first; the run id breaks ties."""
        return (self.start_time, self.run_id)


def _claim(run: Run) -> Claim:
    tags = run.data.tags
    return Claim(
        run.info.run_id,
        tags.get("run_key", ""),
        tags.get(LAUNCHER_TAG, ""),
        holder_name(tags),
        run.info.start_time,
        tags.get(WON_TAG) == "true",
    )


class Claims:
    """This launcher's claims on the cells of one experiment."""

    def __init__(self, client: MlflowClient, experiment: str) -> None:
        self.client = client
        self.exp_id = experiment_id(client, claims_experiment(experiment))
        self.launcher = uuid.uuid4().hex
        self.held: dict[str, str] = {}  # run key -> the run id of our claim on it
        self.won: set[str] = set()
        self._beat_at = time.time()

    def live(self, key: str | None = None) -> dict[str, list[Claim]]:
        """Run key -> its live claims (of ``key`` alone, when given). Claims of dead launchers
        are left out, and ended (KILLED) on the way."""
        query = "attributes.status = 'RUNNING' and tags.kind = 'claim'"
        if key is not None:
            query += f" and tags.run_key = '{key}'"
        now = time.time()
        found: dict[str, list[Claim]] = {}
        for run in search_all(self.client, [self.exp_id], query):
            claim = _claim(run)
            if claim.launcher == self.launcher or holder_alive(
                run.data.tags, run.info.start_time, now
            ):
                found.setdefault(claim.key, []).append(claim)
            else:  # whoever sees it first ends it; doing it twice is harmless
                with contextlib.suppress(Exception):
                    self._end(run.info.run_id, "KILLED", "dead")
        return found

    def others(self, live: dict[str, list[Claim]]) -> dict[str, Claim]:
        """Run key -> the claim of another launcher that holds it (a won one, else the oldest)."""
        held: dict[str, Claim] = {}
        for key, claims in live.items():
            theirs = [c for c in claims if c.launcher != self.launcher]
            if theirs:
                held[key] = min(theirs, key=lambda c: (not c.won, c.order))
        return held

    def stake(self, key: str, label: str) -> None:
        """Put a claim on cell ``key`` (``label``: the cell's name, for the MLflow browser)."""
        tags = {"kind": "claim", "run_key": key, LAUNCHER_TAG: self.launcher, **holder_tags()}
        run = self.client.create_run(self.exp_id, run_name=f"claim {label}", tags=tags)
        self.held[key] = run.info.run_id

    def settle(self, key: str) -> str:
        """Decide our staked claim on ``key`` from a fresh read: ``won``, ``withdrawn`` or
        ``waiting`` (read again later)."""
        ours = self.held[key]
        claims = self.live(key).get(key, [])
        mine = next((c for c in claims if c.run_id == ours), None)
        others = [c for c in claims if c.run_id != ours]
        if mine is not None and not others:
            self.client.set_tag(ours, WON_TAG, "true")
            self.won.add(key)
            return "won"
        if mine is None or any(c.won or c.order < mine.order for c in others):
            self.release(key, "withdrawn")
            return "withdrawn"
        return "waiting"

    def staked(self) -> list[str]:
        """The keys we have staked and not yet won."""
        return [key for key in self.held if key not in self.won]

    def release(self, key: str, outcome: str = "released") -> None:
        """End our claim on ``key``: FINISHED when it was won, KILLED otherwise."""
        run_id = self.held.pop(key)
        status = "FINISHED" if key in self.won else "KILLED"
        self.won.discard(key)
        self._end(run_id, status, outcome)

    def release_all(self) -> None:
        """End every claim we hold (a launcher stopping)."""
        for key in list(self.held):
            with contextlib.suppress(Exception):
                self.release(key, "released" if key in self.won else "withdrawn")

    def heartbeat(self, every_s: float | None = None) -> None:
        """Refresh our claims' heartbeat, at most once per ``every_s`` (`heartbeat_every_s`)."""
        every_s = heartbeat_every_s() if every_s is None else every_s
        now = time.time()
        if now - self._beat_at < every_s:
            return
        self._beat_at = now
        for run_id in self.held.values():
            self.client.set_tag(run_id, HEARTBEAT_TAG, f"{now:.3f}")

    def _end(self, run_id: str, status: str, outcome: str) -> None:
        self.client.set_tag(run_id, OUTCOME_TAG, outcome)
        self.client.set_terminated(run_id, status)
