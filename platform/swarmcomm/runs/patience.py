"""A tracking store that is briefly away: waited for, and said so; one that is wrong: one line.

Launchers and workers of a sweep on several hosts talk to one MLflow server, which may restart,
and that server to a database, which may too. Every call a client of `open_store` makes on a
remote store (``http(s)://`` or a database URI) waits such an outage out: it is tried again
until the store answers, for up to `patience_s` (30 minutes unless ``SWARMCOMM_STORE_PATIENCE_S``
says otherwise), and the process says on stderr what it waits for, when it began and when the
store is back. MLflow's own retries of one request are shortened (a few seconds, unless the
``MLFLOW_HTTP_REQUEST_*`` variables are set) so that the wait shows at once.

Retrying is safe because of what the platform writes: tags and metrics (MLflow stores a metric
value logged twice at the same step and time once), run ends, artifacts under fixed names; and
runs, which `PatientClient.create_run` creates at most once (it finds a run an unanswered
request did create by a tag it gives each new run).

A store that cannot be reached when a command starts (a typo, a server not started) is not
waited for: the command's ``--tracking-uri`` is checked (`check_reachable`), and fails in one
line that names the URI and why.
"""

import functools
import os
import re
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid

from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from swarmcomm.runs import stopping

PATIENCE_ENV = "SWARMCOMM_STORE_PATIENCE_S"
PATIENCE_S = 1800.0
REPORT_EVERY_S = 10.0  # how often a wait says it still waits
CREATE_TAG = "create_request"  # a new run's unique tag: a retried create_run finds its first
# MLflow's retries of one HTTP request, shortened: 3 retries, 1 s apart and doubling (7 s).
MLFLOW_RETRIES = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "3", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1"}
# What a transport failure says, most telling first, and how the wait names it.
_TRANSPORT = (
    (re.compile(r"Connection ?refused"), "connection refused"),
    (re.compile(r"Name or service not known|Temporary failure in name resolution"), "no such host"),
    (re.compile(r"RemoteDisconnected|Connection aborted|Connection reset"), "connection dropped"),
    (re.compile(r"timed out"), "no answer in time"),
    (re.compile(r"Max retries exceeded|ConnectionError|NewConnectionError"), "no connection"),
)
_BAD_GATEWAY = re.compile(r"error code (502|503|504)\b")
_DATABASE = re.compile(
    r"OperationalError|server closed the connection|connection failed|terminating connection|"
    r"the database system is (starting|shutting) up"
)


def patience_s() -> float:
    """How long a call waits for an away store, in seconds (``SWARMCOMM_STORE_PATIENCE_S``)."""
    raw = os.environ.get(PATIENCE_ENV, "")
    try:
        return float(raw) if raw else PATIENCE_S
    except ValueError:
        raise ValueError(f"{PATIENCE_ENV}={raw!r} is not a number of seconds") from None


def is_remote(uri: str) -> bool:
    """Is ``uri`` a store on another process's side: an MLflow server or a database server?"""
    scheme = urllib.parse.urlsplit(uri).scheme.split("+")[0]
    return scheme in ("http", "https", "postgresql", "mysql", "mssql")


def away_reason(error: BaseException) -> str | None:
    """Why the store did not answer, when ``error`` says it is away (unreachable, restarting, its
    database gone for a moment); None for any other error (a bad request, a missing run)."""
    text = str(error)
    database_error = type(error).__name__ == "OperationalError"  # SQLAlchemy's, psycopg's
    if not (isinstance(error, MlflowException) or database_error):
        return None
    if database_error or _DATABASE.search(text):
        return "its database does not answer"
    if match := _BAD_GATEWAY.search(text):
        return f"HTTP {match.group(1)}"
    return next((name for pattern, name in _TRANSPORT if pattern.search(text)), None)


class Outage:
    """One wait for an away store: says when it begins, every `REPORT_EVERY_S`, and when it
    ends."""

    def __init__(self, uri: str) -> None:
        self.uri = _shown(uri)
        self.began = time.monotonic()
        self._said_at = -REPORT_EVERY_S

    def waited_s(self) -> float:
        return time.monotonic() - self.began

    def report(self, reason: str) -> None:
        now = time.monotonic()
        if now - self._said_at >= REPORT_EVERY_S:
            self._said_at = now
            _say(f"waiting for the tracking store {self.uri}: {reason} ({self.waited_s():.0f} s)")

    def ended(self) -> None:
        global _BACK_AT
        _BACK_AT = time.time()
        _say(f"the tracking store {self.uri} answers again, after {self.waited_s():.0f} s")


_BACK_AT = 0.0


def store_back_at() -> float:
    """When this process's last wait for its store ended (seconds since the epoch; 0: never).

    Nobody could refresh a heartbeat while the store was away, so a holder's silence counts
    only from then (`liveness.holder_alive`): after an outage longer than the heartbeat
    timeout, the launchers do not take each other's live cells for dead.
    """
    return _BACK_AT


def _say(line: str) -> None:
    print(f"{time.strftime('%H:%M:%S')} {line}", file=sys.stderr, flush=True)


def _shown(uri: str) -> str:
    """``uri`` without a password."""
    parts = urllib.parse.urlsplit(uri)
    if parts.password:
        netloc = parts.netloc.replace(f":{parts.password}@", ":***@")
        return urllib.parse.urlunsplit(parts._replace(netloc=netloc))
    return uri


def patiently(call, uri: str, *args, **kwargs):
    """``call(*args, **kwargs)``, tried again while the store ``uri`` is away (for up to
    `patience_s`; not once a signal asked this process to stop); any other error is raised at
    once."""
    outage: Outage | None = None
    delay = 0.5
    while True:
        try:
            result = call(*args, **kwargs)
        except Exception as error:
            reason = away_reason(error)
            if reason is None or stopping.requested() is not None:  # a stop does not wait
                raise
            outage = outage or Outage(uri)
            if outage.waited_s() > patience_s():
                raise RuntimeError(
                    f"the tracking store {outage.uri} was away for {outage.waited_s():.0f} s "
                    f"({reason}); gave up (the limit: {PATIENCE_ENV}={patience_s():.0f})"
                ) from error
            outage.report(reason)
            time.sleep(delay)
            delay = min(5.0, delay * 2)
            continue
        if outage is not None:
            outage.ended()
        return result


class PatientClient(MlflowClient):
    """An `MlflowClient` whose every public call waits out an outage of its store (`patiently`).

    `create_run` tags each new run with a unique ``create_request``: when its request went out
    but no answer came back, the retry finds the run the store did make instead of making a
    second.
    """

    def create_run(self, experiment_id, start_time=None, tags=None, run_name=None):
        request = uuid.uuid4().hex
        tags = {**(tags or {}), CREATE_TAG: request}
        tried = False

        def once():
            nonlocal tried
            if tried:  # an earlier try may have made it without an answer coming back
                query = f"tags.{CREATE_TAG} = '{request}'"
                made = MlflowClient.search_runs(self, [experiment_id], query, max_results=1)
                if made:
                    return made[0]
            tried = True
            return MlflowClient.create_run(self, experiment_id, start_time, tags, run_name)

        return patiently(once, self.tracking_uri)


def _patient_method(name: str):
    method = getattr(MlflowClient, name)

    @functools.wraps(method)
    def call(self, *args, **kwargs):
        return patiently(method, self.tracking_uri, self, *args, **kwargs)

    return call


for _name, _value in vars(MlflowClient).items():
    if callable(_value) and not _name.startswith("_") and _name not in vars(PatientClient):
        setattr(PatientClient, _name, _patient_method(_name))


def shorten_mlflow_retries() -> None:
    """Let MLflow give up one request after a few seconds (unless the user set its variables),
    so that `patiently` takes over and says what it waits for."""
    for variable, value in MLFLOW_RETRIES.items():
        os.environ.setdefault(variable, value)


def check_reachable(uri: str, timeout_s: float = 10.0) -> None:
    """Raise a one-line ``ValueError`` naming ``uri`` when nothing answers there: no HTTP server
    (any answer counts, a 503 of a server whose database restarts too), or a PostgreSQL server
    that refuses the connection."""
    scheme = urllib.parse.urlsplit(uri).scheme
    if scheme in ("http", "https"):
        reason = _http_unreachable(uri, timeout_s)
    elif scheme.split("+")[0] == "postgresql":
        reason = _postgres_unreachable(uri, timeout_s)
    else:
        return
    if reason:
        raise ValueError(f"tracking URI {_shown(uri)} cannot be reached: {reason}")


def _http_unreachable(uri: str, timeout_s: float) -> str | None:
    probe = f"{uri.rstrip('/')}/api/2.0/mlflow/experiments/search?max_results=1"
    try:
        with urllib.request.urlopen(probe, timeout=timeout_s):
            return None
    except urllib.error.HTTPError as error:  # it answers: a server, if perhaps not MLflow's
        if error.code == 403 and b"Invalid Host header" in error.read():
            name = urllib.parse.urlsplit(uri).netloc
            return (
                f"the server refuses to be reached as {name} (start it with "
                f"`platform ui ... --allowed-hosts {name.split(':')[0]},{name.split(':')[0]}:*`)"
            )
        return None
    except urllib.error.URLError as error:
        reason = error.reason
        return getattr(reason, "strerror", None) or str(reason)
    except OSError as error:  # a timeout, a reset
        return error.strerror or str(error) or type(error).__name__


def _postgres_unreachable(uri: str, timeout_s: float) -> str | None:
    import sqlalchemy

    try:
        engine = sqlalchemy.create_engine(
            uri, connect_args={"connect_timeout": int(timeout_s)}, poolclass=sqlalchemy.NullPool
        )
        with engine.connect():
            return None
    except ModuleNotFoundError as error:
        return f"its driver is not installed ({error.name}: pip install -e '.[cluster]')"
    except Exception as error:  # noqa: BLE001 - the driver's error, whatever its class
        lines = [line.strip() for line in str(error).splitlines() if line.strip()]
        first = lines[0] if lines else type(error).__name__
        return re.sub(r"^\(\w+(\.\w+)*\) ", "", first)
