"""Every dashboard page through streamlit.testing, on a store filled by a real smoke sweep."""

import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest

from swarmcomm.analysis.figures import PANEL_TITLES, wrapped_title
from swarmcomm.learn.devices import describe_device, resolve_device
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.registry import load_sweep

APP = str(Path(__file__).resolve().parents[2] / "dashboards" / "app.py")
PAGE_FILES = {
    "Sweeps": "views/sweeps.py",
    "Learning curves": "views/curves.py",
    "Comparison": "views/comparison.py",
    "Run": "views/run.py",
    "Replay": "views/replay.py",
    "Export": "views/export.py",
}
PAGES = list(PAGE_FILES)


def open_page(page: str, sweep: str | None = "smoke") -> AppTest:
    at = AppTest.from_file(APP, default_timeout=180)
    at.run()
    at.switch_page(PAGE_FILES[page]).run()
    if sweep and at.selectbox:
        options = at.selectbox[0].options
        label = next(o for o in options if o.split(" · ")[0] == sweep)  # "smoke · smoke · 2 seeds"
        at.selectbox[0].set_value(label).run()
    assert not at.exception, [e.message for e in at.exception]
    return at


class TableCells(HTMLParser):
    """The text of every cell of an HTML table, row by row (the header row first)."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.cell: list[str] | None = None

    def handle_starttag(self, tag, attrs) -> None:
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self.cell = []

    def handle_endtag(self, tag) -> None:
        if tag in ("td", "th") and self.cell is not None:
            self.rows[-1].append("".join(self.cell).strip())
            self.cell = None

    def handle_data(self, data) -> None:
        if self.cell is not None:
            self.cell.append(data)


def sweeps_table(at: AppTest) -> pd.DataFrame:
    """The Sweeps page's table as the browser gets it (an HTML table in a markdown element),
    counts as numbers and blank cells as missing."""
    [html] = [m.value for m in at.markdown if "<table" in m.value]
    parser = TableCells()
    parser.feed(html)
    header, *rows = parser.rows
    table = pd.DataFrame(rows, columns=header).replace("", np.nan)
    for column in table.columns.drop(["sweep", "error"], errors="ignore"):
        table[column] = pd.to_numeric(table[column])
    return table


@pytest.mark.parametrize("page", PAGES)
def test_every_page_renders_on_a_smoke_sweep(filled_store, monkeypatch, page):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    at = open_page(page, None if page == "Sweeps" else "smoke")
    if page == "Sweeps":
        table = sweeps_table(at)
        smoke = table[table.sweep == "smoke · smoke · 2 seeds"].iloc[0]
        assert smoke["finished"] == 4
    if page == "Learning curves":
        charts = at.get("plotly_chart")
        assert len(charts) == 1
        assert "(n=2)" in charts[0].proto.spec
        metric = at.selectbox[1]  # the return, then what the edge task declares, described
        assert metric.options[:3] == [
            "return_mean: mean episode return",
            "edges: pairs 10-16 cm apart, per step (↑)",
            "too_close: pairs at most 7 cm apart, per step (↓)",
        ]
    if page == "Comparison":
        final = at.dataframe[0].value
        assert set(final["variant"]) == {"2d", "sensor"} and (final["seeds"] == 2).all()
        task_table = at.dataframe[1].value
        assert {"edges", "too_close"} <= set(task_table.columns)
        assert set(task_table["variant"]) == {"2d", "sensor"}
    if page == "Run":
        assert at.dataframe[0].value.shape[0] > 20  # the config
    if page == "Replay":
        assert at.get("imgs") or at.get("image")
        assert at.selectbox[2].options[0] == "last.pt"  # checkpoints, newest first
        assert "iter_00001.pt" in at.selectbox[2].options
        assert "10 robots" in at.get("image")[0].proto.imgs[0].caption  # as trained
        at.selectbox[3].set_value(20).run()  # the policy of 10 robots acting for 20
        assert not at.exception
        assert "20 robots" in at.get("image")[0].proto.imgs[0].caption
    if page == "Export":
        assert len(at.get("download_button")) == 4


def test_the_paper_panels_and_claims_appear_on_a_paper_shaped_sweep(
    filled_store, monkeypatch, tmp_path
):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    experiments = tmp_path / "experiments"
    experiments.mkdir()
    (experiments / "edge-obs.toml").write_text(
        'budget = "smoke"\nseeds = 2\n[grid]\ntask = ["edge"]\nprotocol = ["2d", "sensor"]\n'
        "history = [2]\n"
    )
    # The paper sweep's three panels (their cells are the smoke sweep's runs).
    (experiments / "edge-history.toml").write_text(
        'budget = "smoke"\nseeds = 2\n[grid]\ntask = ["edge"]\nprotocol = ["2d"]\nhistory = [2]\n'
    )
    (experiments / "link-obs.toml").write_text(
        'budget = "smoke"\nseeds = 2\n[grid]\ntask = ["edge"]\nprotocol = ["sensor"]\n'
        "history = [2]\n"
    )
    (experiments / "paper.toml").write_text('include = ["edge-history", "edge-obs", "link-obs"]\n')
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(experiments))
    at = open_page("Comparison", "edge-obs")
    text = " ".join(m.value for m in at.markdown)
    assert "every protocol forms some edges" in text

    at = open_page("Learning curves", "paper")
    charts = at.get("plotly_chart")
    assert len(charts) == 3
    for chart, part in zip(charts, ("edge-history", "edge-obs", "link-obs"), strict=True):
        spec = json.loads(chart.proto.spec)
        assert spec["layout"]["title"]["text"] == wrapped_title(PANEL_TITLES[part])
        assert spec["layout"]["yaxis"]["title"]["text"] == "return per episode (50 steps)"


def test_an_empty_store_beside_the_reference_says_one_next_step_with_the_paper_picked(
    tmp_path, monkeypatch
):
    """This checkout's results/reference is the reference archive: importing it is the next
    step (the box above every page), not training a sweep for hours."""
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    for page in [p for p in PAGES if p != "Sweeps"]:
        at = open_page(page, None)
        messages = [i.value for i in at.info]
        assert any("import the reference results (above)" in m for m in messages), page
        assert not any("platform sweep" in m for m in messages), page
        if at.selectbox:
            assert at.selectbox[0].value.startswith("paper · "), page


def test_an_empty_store_shows_friendly_messages(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    monkeypatch.setenv("SWARMCOMM_REFERENCE", str(tmp_path / "no-reference"))
    at = open_page("Sweeps", None)  # the store as the path of its database, not a sqlite URI
    assert [c.value for c in at.sidebar.caption] == [f"store: {tmp_path / 'results' / 'mlflow.db'}"]
    for page in PAGES:
        at = open_page(page, None if page == "Sweeps" else "smoke")
        if page != "Sweeps":
            assert any("No runs recorded" in i.value for i in at.info), page
        else:  # every experiment file, none run
            table = sweeps_table(at)
            assert table.sweep.str.endswith("(not launched by name)").all()
            assert {name.split(" · ")[0] for name in table.sweep} >= {"paper", "smoke"}
            assert (table.finished == 0).all()


def test_run_page_shows_an_evaluation(filled_store, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    at = open_page("Run")
    run_id = next(r for r in load_sweep_run_ids())
    runs_train.evaluate_run(run_id, [3, 6], episodes=1)
    label = next(o for o in at.selectbox[1].options if run_id[:8] in o)
    at.selectbox[1].set_value(label).run()
    assert not at.exception
    tables = [t.value for t in at.dataframe]
    assert any("agents" in t.columns and list(t["agents"]) == [3, 6] for t in tables)
    assert "Diagnostics" in [h.value for h in at.subheader]
    metric_captions = [c.value for c in at.caption]
    where = f"trained on {describe_device(resolve_device('auto'))}, acting on cpu"
    assert where in metric_captions
    for metric in ("return_mean", "kl", "value_loss", "agent_steps_per_s", "edges", "too_close"):
        assert metric in metric_captions, metric
    # 6 training metrics, the edge task's 2 declared metrics, 4 diagnostics, drawn
    assert len(at.get("vega_lite_chart")) == 12
    captions = " ".join(c.value for c in at.caption)
    for metric in ("explained_variance", "rewarded_fraction", "entropy", "policy_std"):
        assert f"**{metric}**" in captions, metric


def load_sweep_run_ids() -> list[str]:
    from swarmcomm.analysis import sweep_runs
    from swarmcomm.runs.tracking import open_store

    return list(sweep_runs(open_store(), load_sweep("smoke"))["run_id"])


def test_platform_export_writes_figures_and_tables(filled_store, monkeypatch, tmp_path, capsys):
    from swarmcomm.cli import main

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    assert main(["export", "smoke", "--format", "png", "svg", "csv", "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"smoke.png", "smoke.svg", "smoke-curves.csv", "smoke-final.csv"}
    assert (tmp_path / "smoke.png").read_bytes()[:4] == b"\x89PNG"
    assert "<svg" in (tmp_path / "smoke.svg").read_text()[:500]


def test_export_of_a_sweep_without_runs_exits_2(tmp_path, monkeypatch, capsys):
    from swarmcomm.cli import main

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    assert main(["export", "edge-history", "--out", str(tmp_path)]) == 2
    assert "no recorded runs" in capsys.readouterr().err


def test_a_sweep_run_with_other_seeds_shows_as_it_was_run(three_seed_store, monkeypatch):
    """The store, not the experiment file (2 seeds), says what the smoke sweep holds."""
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(three_seed_store / "results"))
    at = open_page("Sweeps", None)
    table = sweeps_table(at)
    row = table[table.sweep == "smoke · smoke · 3 seeds"].iloc[0]
    assert (row["cells"], row["finished"]) == (6, 6)
    assert not table.sweep.str.startswith("smoke · smoke · 2 seeds").any()
    assert "edge-history · 5M · 8 seeds (not launched by name)" in set(table.sweep)
    for page in ("Learning curves", "Comparison", "Export", "Run", "Replay"):
        at = AppTest.from_file(APP, default_timeout=180)
        at.query_params["page"] = page
        at.query_params["sweep"] = "smoke"  # a link: the recorded invocation is picked
        at.run()
        assert not at.exception, [e.message for e in at.exception]
        assert at.selectbox[0].value == "smoke · smoke · 3 seeds", page
        if page == "Learning curves":
            assert "(n=3)" in at.get("plotly_chart")[0].proto.spec
        if page == "Comparison":
            assert (at.dataframe[0].value["seeds"] == 3).all()
        if page in ("Run", "Replay"):
            runs = at.selectbox[1].options  # every run of the invocation, seed 2 included
            assert len(runs) == 6 and sum(" seed 2 " in r for r in runs) == 2, page


def test_pages_offer_live_refresh_only_while_cells_run(filled_store, monkeypatch):
    from mlflow.tracking import MlflowClient

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    at = open_page("Learning curves")
    assert not at.toggle  # every smoke cell is finished: nothing to watch
    client = MlflowClient(f"sqlite:///{filled_store / 'results' / 'mlflow.db'}")
    run_id = load_sweep_run_ids()[0]
    client.update_run(run_id, "RUNNING")
    try:
        for page in ("Learning curves", "Sweeps"):
            at = open_page(page, None if page == "Sweeps" else "smoke")
            assert at.toggle and at.toggle[0].value is True, page  # on by default
            assert "refresh every 5 s" in at.toggle[0].label
            at.toggle[0].set_value(False).run()  # paused
            assert not at.exception
    finally:
        client.set_terminated(run_id, "FINISHED")


def test_an_empty_store_offers_the_reference_results_and_imports_them(
    filled_store, tmp_path, monkeypatch
):
    from helpers import client_for
    from swarmcomm.runs.archive import archive_sweeps

    reference = tmp_path / "reference"
    archive_sweeps(client_for(filled_store), ["smoke"], reference)
    monkeypatch.setenv("SWARMCOMM_REFERENCE", str(reference))
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    at = open_page("Sweeps", None)
    [offer] = [i.value for i in at.info if "platform import" in i.value]
    assert f"The 4 runs behind REPRODUCTION.md are archived in `{reference}`" in offer
    assert f"`platform import {reference}`" in offer
    at.button(key="import_reference").click().run()
    assert not at.exception, [e.message for e in at.exception]
    table = sweeps_table(at).set_index("sweep")
    [label] = [s for s in table.index if s.startswith("smoke ·")]
    assert table.loc[label, "finished"] == 4  # recorded as run, every cell finished
    assert not any("platform import" in i.value for i in at.info)  # the offer is gone
    # The imported runs are runs like any other: their page and an episode of their policy.
    run = open_page("Run")
    captions = [c.value for c in run.caption]
    assert any(c.startswith(f"imported from the archive {reference} (run ") for c in captions)
    replay = open_page("Replay")
    assert replay.get("imgs") or replay.get("image")
    assert replay.selectbox[2].options == ["last.pt"]  # the final policy, all an archive keeps


POLICIES = Path(__file__).resolve().parents[2] / "results" / "policies"


def shipped_return(name: str, seed: int) -> float:
    """An episode's return of a shipped policy's mean actions, played outside the dashboard."""
    from swarmcomm.env import SwarmEnv
    from swarmcomm.learn.play import mean_actions, play
    from swarmcomm.runs.policies import load_policy_file

    config, policy = load_policy_file(POLICIES / name)
    env = SwarmEnv(config.env_config(n_envs=1, seed=seed), auto_reset=False)
    return float(play(env, mean_actions(policy), config.episode_steps).rewards.sum())


def test_replay_of_a_shipped_policy_from_its_address_and_the_next_episode(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))  # no store needed
    at = AppTest.from_file(APP, default_timeout=300)
    at.query_params.update(page="Replay", policy="link-2dsp-r024.pt", seed="3")
    at.run()
    assert not at.exception, [e.message for e in at.exception]
    assert at.selectbox(key="replay_policy").value == "link-2dsp-r024.pt"
    assert at.number_input[0].value == 3
    [shown] = [m for m in at.metric if m.label == "return of this episode"]
    assert float(shown.value) == pytest.approx(shipped_return("link-2dsp-r024.pt", 3), abs=0.05)
    at.button(key="replay_next").click().run()
    assert at.number_input[0].value == 4
    assert at.query_params["seed"] == ["4"] or at.query_params["seed"] == "4"


def test_replay_shows_by_default_the_best_of_the_first_episodes(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    at = AppTest.from_file(APP, default_timeout=300)
    at.query_params.update(page="Replay", policy="edge-2d.pt")
    at.run()
    assert not at.exception, [e.message for e in at.exception]
    returns = [shipped_return("edge-2d.pt", seed) for seed in range(4)]
    best = int(np.argmax(returns))
    assert at.number_input[0].value == best
    assert any("the one with the highest return" in c.value for c in at.caption)
    [shown] = [m for m in at.metric if m.label == "return of this episode"]
    assert float(shown.value) == pytest.approx(max(returns), abs=0.05)


MIXED_SIZES = """description = "me-nn on 4 robots, and on 4 and 8 at once"
budget = "smoke"
seeds = 1
[grid]
task = ["edge"]
history = [2]
n_agents = [4, "4-8"]
[arms.me-nn]
protocol = "set"
network = "me-nn"
"""


def test_a_sweep_of_mixed_swarm_sizes_shows_with_its_returns_per_size(tmp_path, monkeypatch):
    """A cell trained on 4 and 8 robots at once beside one on 4: listed, compared, its return
    per size on the curves, replayed at its largest size or any other."""
    from swarmcomm.cli import main

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(tmp_path / "experiments"))
    (tmp_path / "experiments").mkdir()
    (tmp_path / "experiments" / "sizes.toml").write_text(MIXED_SIZES)
    assert main(["sweep", "sizes", "--workers", "2"]) == 0

    table = sweeps_table(open_page("Sweeps", None))
    assert table.set_index("sweep").loc["sizes · smoke · 1 seeds", "finished"] == 2
    final = open_page("Comparison", "sizes").dataframe[0].value
    assert set(final["variant"]) == {"me-nn-n4", "me-nn-n4-8"}

    at = open_page("Learning curves", "sizes")
    metric = at.selectbox[1]
    assert [o.split(":")[0] for o in metric.options[:3]] == [
        "return_mean",
        "return_mean_n4",
        "return_mean_n8",
    ]
    assert metric.options[2].endswith("mean episode return of the arenas of 8 robots")
    metric.set_value("return_mean_n8").run()
    assert not at.exception, [e.message for e in at.exception]
    names = [
        trace.get("name") for trace in json.loads(at.get("plotly_chart")[0].proto.spec)["data"]
    ]
    assert names == ["me-nn-n4-8 band", "me-nn-n4-8 (n=1)"]  # the single size logs no n8

    at = open_page("Replay", "sizes")
    mixed = next(o for o in at.selectbox[1].options if "me-nn-n4-8" in o)
    at.selectbox[1].set_value(mixed).run()
    assert "8 robots" in at.get("image")[0].proto.imgs[0].caption  # as trained: its largest
    at.selectbox[3].set_value(5).run()
    assert not at.exception, [e.message for e in at.exception]
    assert "5 robots" in at.get("image")[0].proto.imgs[0].caption


def test_an_experiment_file_that_does_not_load_is_listed_with_its_error(
    filled_store, monkeypatch, tmp_path
):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(tmp_path))
    (tmp_path / "typo.toml").write_text(
        'budget = "smoke"\n[grid]\ntask = ["edge"]\nprotocl = ["2d"]\n'
    )
    table = sweeps_table(open_page("Sweeps", None)).set_index("sweep")
    assert "protocl" in table.loc["typo", "error"]
    assert table.loc["smoke · smoke · 2 seeds", "finished"] == 4  # the recorded sweep still
