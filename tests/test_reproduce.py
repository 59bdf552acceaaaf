"""`platform reproduce` end to end at the smoke budget: real sweeps, store, evaluations, figures."""

import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mlflow.tracking import MlflowClient
from PIL import Image

from helpers import kernel_paths_experiment
from swarmcomm.analysis.report import block, replace_blocks
from swarmcomm.cli import main

PANELS = {
    "edge-history": ["h2", "h4", "h8"],
    "edge-obs": ["2d", "1d", "d", "b", "sensor"],
    "link-obs": ["sensor", "1d", "2d", "2dsp"],
}
PROSE = "Hand-written analysis that must survive a rewrite."
EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
TINY_LINK = """
description = "link, 2d vs 2dsp, tiny"
budget = "smoke"
seeds = 2
[grid]
task = ["link"]
protocol = ["2d", "2dsp"]
history = [2]
"""
# A supplement that is a paper panel at other settings (a file that includes link-obs): a part
# named link-obs, here the same cells as the smoke grid's link-obs 2d and 2dsp, so nothing more
# is trained.
TINY_PANEL_PART = """
budget = "smoke"
seeds = 2
[overrides]
radius = 0.24
[grid]
task = ["link"]
protocol = ["2d", "2dsp"]
history = [2]
"""
TINY_ABLATION = """
description = "link/2dsp, two arms, tiny"
budget = "smoke"
seeds = 2
baseline = "plain"
[overrides]
task = "link"
protocol = "2dsp"
[arms.plain]
[arms.central]
critic = "central"
"""
# The representation grid (`ReportSpec.representations` names mean-embeddings), made tiny: the
# edge task's histogram and the three set networks, on 10 robots and on 5 and 10 together.
TINY_REPRESENTATIONS = """
budget = "smoke"
seeds = 2
[grid]
task = ["edge"]
history = [2]
n_agents = [10, [5, 10]]
[arms.2d]
protocol = "2d"
[arms.me-nn]
protocol = "set"
network = "me-nn"
[arms.me-rbf]
protocol = "set"
network = "me-rbf"
[arms.concat-k]
protocol = "set"
network = "concat-k"
"""


def test_replace_blocks_keeps_the_prose_and_appends_missing_blocks():
    text = f"# Report\n{PROSE}\n<!-- BEGIN generated: a -->\nold\n<!-- END generated: a -->\nend"
    new = replace_blocks(text, {"a": "new $1 \\1", "b": "added"})
    assert PROSE in new and new.count("BEGIN generated: a") == 1 and "old" not in new
    assert "new $1 \\1" in new  # replacement text taken literally, not as a regex template
    assert new.index("generated: a") < new.index("end") < new.index("BEGIN generated: b")
    assert replace_blocks(new, {"a": "new $1 \\1", "b": "added"}) == new


def table_rows(report: str, name: str) -> list[list[str]]:
    """The data rows of the markdown table inside generated block ``name``."""
    body = re.search(
        f"<!-- BEGIN generated: {name} -->(.*?)<!-- END generated: {name} -->", report, re.S
    ).group(1)
    lines = [line for line in body.strip().splitlines() if line.startswith("|")][2:]
    return [[cell.strip() for cell in line.strip("|").split("|")] for line in lines]


@dataclass
class Reproduced:
    """A tiny `platform reproduce` run: its folder, report, figures, arguments, first report."""

    root: Path
    report: Path
    figures: Path
    args: list[str]
    text: str

    def use(self, monkeypatch) -> None:
        """Point the store and the experiments folder at this run's (for a test's duration)."""
        monkeypatch.setenv("SWARMCOMM_RESULTS", str(self.root / "results"))
        monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(self.root / "experiments"))


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory) -> Reproduced:
    """The smoke-budget grid (2 seeds) with three supplements, reproduced once per module."""
    tmp_path = tmp_path_factory.mktemp("reproduce")
    experiments = shutil.copytree(EXPERIMENTS, tmp_path / "experiments")
    (experiments / "tiny-link.toml").write_text(TINY_LINK)
    (experiments / "tiny-ablation.toml").write_text(TINY_ABLATION)
    panel = tmp_path / "panel"
    panel.mkdir()
    (panel / "link-obs.toml").write_text(TINY_PANEL_PART)
    (panel / "tiny-panel.toml").write_text('include = ["link-obs"]\n')
    (experiments / "tiny-me-edge.toml").write_text(TINY_REPRESENTATIONS)
    (experiments / "mean-embeddings.toml").write_text('include = ["tiny-me-edge"]\n')
    # the kernel-paths check (`ReportSpec.departure_sweeps` names it), made tiny: the smoke
    # grid's edge/2d h2 cells (no training) and the same on the narrowest CPU kernels
    (experiments / "kernel-paths.toml").write_text(kernel_paths_experiment(seeds=2))
    report = tmp_path / "REPRODUCTION.md"
    figures = tmp_path / "figures"
    args = ["reproduce", "--budget", "smoke", "--seeds", "2", "--workers", "2"]
    args += ["--agents", "3,6", "--episodes", "2", "--report", str(report)]
    args += ["--figures", str(figures), "--supplement", "tiny-link"]
    args += ["--supplement", "tiny-ablation", "--supplement", str(panel / "tiny-panel.toml")]
    args += ["--supplement", "mean-embeddings", "--supplement", "kernel-paths"]
    result = Reproduced(tmp_path, report, figures, args, "")
    with pytest.MonkeyPatch.context() as monkeypatch:
        result.use(monkeypatch)
        assert main(args) == 0
    result.text = report.read_text()
    return result


def test_reproduce_runs_the_grid_and_writes_the_report(reproduced, monkeypatch):
    reproduced.use(monkeypatch)
    tmp_path, report, figures, args = (
        reproduced.root,
        reproduced.report,
        reproduced.figures,
        reproduced.args,
    )
    text = report.read_text()
    for panel, variants in PANELS.items():
        rows = table_rows(text, f"final-{panel}")
        assert [row[0] for row in rows] == variants
        assert all(row[1] == "2" for row in rows)  # two seeds each
    claims = table_rows(text, "claims")
    assert len(claims) == 7
    verdicts = [c[3].split("**")[1] for c in claims]
    assert all(v in ("supported", "not supported", "inconclusive") for v in verdicts)
    edge_sizes = table_rows(text, "sizes-edge")
    assert [(r[0], r[1]) for r in edge_sizes] == [
        ("2d (trained on 10)", "3"),
        ("2d (trained on 10)", "6"),
        ("random actions", "3"),
        ("random actions", "6"),
    ]
    link_policies = {r[0] for r in table_rows(text, "sizes-link")}
    assert link_policies == {"2d (trained on 10)", "2dsp (trained on 10)", "random actions"}
    assert "finished runs: 22 of 22" in text
    supplement = table_rows(text, "final-tiny-link")
    assert [row[0] for row in supplement[:2]] == ["2d", "2dsp"]
    assert supplement[-1][1] == "2dsp beats 2d"  # its claims table follows its final table
    panel_sizes = {r[0] for r in table_rows(text, "sizes-tiny-panel")}
    assert panel_sizes == {"2d (trained on 10)", "2dsp (trained on 10)", "random actions"}
    ablation = table_rows(text, "ablation-tiny-ablation")
    assert [(row[0], row[1], row[2]) for row in ablation] == [
        ("plain", "(the baseline)", "2"),
        ("central", "critic=central", "2"),
    ]
    assert ablation[0][4] == "" and re.fullmatch(r"[+-]\d+\.\d \[.*\]", ablation[1][4])
    kernels = table_rows(text, "ablation-kernel-paths")
    assert [(row[0], row[1], row[2]) for row in kernels] == [
        ("native", "(the baseline)", "2"),
        ("narrow", "kernel_paths=narrow", "2"),
    ]
    floats = re.search(
        r"policy's std differs at all from the `native` run of the same seed: (.*?)\. ", text
    )
    # the floats part at the first or second update (in its smoke budget's two iterations)
    assert re.fullmatch(r"narrow: seed 0 at iteration [12], seed 1 at iteration [12]", floats[1])
    returns = re.search(r"training return differs at all .*?: (.*?)\.\n", text)
    assert re.fullmatch(
        r"narrow: seed 0 (at iteration \d|never), seed 1 (at .*|never)", returns.group(1)
    )
    bounds = table_rows(text, "bounds-tiny-ablation")
    assert [(row[0], row[1]) for row in bounds[:3]] == [
        ("scripted chain", str(n)) for n in (3, 5, 6)
    ]
    assert float(bounds[1][3].rstrip("%")) > 50  # the chain links 5 robots most of the time

    for panel in [*PANELS, "tiny-link"]:
        for suffix in ("png", "svg"):
            assert (figures / f"{panel}.{suffix}").stat().st_size > 1000
    pixels = np.asarray(Image.open(figures / "paper.png").convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50

    client = MlflowClient(f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}")
    check_against_the_store(client, text)

    # A rewrite keeps the prose, trains nothing, evaluates nothing again, replaces stale numbers.
    stale = text.replace("# Reproducing the paper", f"# Reproducing the paper\n{PROSE}")
    first_row = "| " + " | ".join(table_rows(text, "final-link-obs")[0]) + " |"
    stale = stale.replace(
        first_row, "| sensor | 2 | 999.9 ± 0.0 | 999.9 [1.0, 2.0] | 1% | 0.01 | |"
    )
    report.write_text(stale)
    experiment = client.get_experiment_by_name("sweeps").experiment_id
    before = client.search_runs([experiment], "tags.kind = 'cell'")
    assert main([*args, "--no-train"]) == 0
    after = client.search_runs([experiment], "tags.kind = 'cell'")
    assert {r.info.run_id for r in after} == {r.info.run_id for r in before}
    assert PROSE in report.read_text()
    assert "999.9" not in report.read_text()
    assert table_rows(report.read_text(), "final-link-obs") == table_rows(text, "final-link-obs")
    evaluated = [r for r in after if "eval_return_mean_n3" in r.data.metrics]
    assert len(evaluated) == 3 * 2  # edge 2d, link 2d, link 2dsp; two seeds each
    for run in evaluated:
        assert len(client.get_metric_history(run.info.run_id, "eval_return_mean_n3")) == 1


def test_a_representation_grid_gets_every_policy_on_every_size_and_the_follow_ups_claims(
    reproduced,
):
    text = reproduced.text
    variants = [f"{r}-n{n}" for r in ("2d", "me-nn", "me-rbf", "concat-k") for n in ("10", "5-10")]
    final = table_rows(text, "final-mean-embeddings")
    assert [row[0] for row in final[: len(variants)]] == variants
    statements = [row[1] for row in final[len(variants) + 2 :]]  # the claims table follows
    assert statements == [
        "neural-network features are best (trained on 10 robots)",
        "neural-network features are best (trained on 5-10 robots)",
        "mean-embedding policies transfer across swarm sizes",
    ]
    sizes = table_rows(text, "sizes-tiny-me-edge")
    policies = [(row[0], row[1]) for row in sizes]
    assert ("me-nn-n10 (trained on 10)", "100") in policies
    assert ("me-nn-n5-10 (trained on 5-10)", "40") in policies
    assert [n for p, n in policies if p == "random actions"] == ["5", "10", "20", "40", "100"]
    assert len(policies) == len(variants) * 5 + 5


BLOCK = re.compile(r"<!-- BEGIN generated: (\S+) -->\n(.*?)<!-- END generated: \1 -->", re.S)


def generated_blocks(text: str) -> dict[str, str]:
    """Every generated block by name, less the setup block's "written" timestamp."""
    return {
        name: re.sub(r"^- written .*$", "", body, flags=re.M) for name, body in BLOCK.findall(text)
    }


def test_a_block_an_appendix_holds_is_rewritten_there_and_not_in_the_report(
    reproduced, tmp_path, monkeypatch
):
    """The report's long supplements live in files of their own beside it (`ReportSpec.
    appendices`): their blocks are regenerated in place; the rest stays in the report."""
    reproduced.use(monkeypatch)
    report = tmp_path / "REPRODUCTION.md"
    main_text = replace_blocks(reproduced.text, {"ablation-tiny-ablation": ""})
    main_text = main_text.replace(
        block("ablation-tiny-ablation", ""), "See docs/reproduction/link-task.md."
    )
    report.write_text(main_text)
    appendix = tmp_path / "docs" / "reproduction" / "link-task.md"
    appendix.parent.mkdir(parents=True)
    appendix.write_text("# The link task\n\n" + block("ablation-tiny-ablation", "stale") + "\n")
    args = list(reproduced.args)
    args[args.index("--report") + 1] = str(report)
    args[args.index("--figures") + 1] = str(tmp_path / "figures")
    assert main([*args, "--no-train"]) == 0
    expected = generated_blocks(reproduced.text)["ablation-tiny-ablation"]
    assert generated_blocks(appendix.read_text()) == {"ablation-tiny-ablation": expected}
    regenerated = report.read_text()
    assert "ablation-tiny-ablation" not in generated_blocks(regenerated)
    assert generated_blocks(regenerated)["claims"] == generated_blocks(reproduced.text)["claims"]


def test_a_fresh_store_imports_the_archive_and_regenerates_every_block(
    reproduced, tmp_path, monkeypatch, capsys
):
    """Archive the report's sweeps, import them into an empty store, regenerate: same report."""
    reproduced.use(monkeypatch)
    archive = tmp_path / "reference"
    sweeps = ["paper", "tiny-link", "tiny-ablation", "tiny-panel", "mean-embeddings"]
    sweeps += ["kernel-paths"]
    assert main(["archive", *sweeps, "--out", str(archive)]) == 0
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "fresh-clone"))
    assert main(["import", str(archive)]) == 0
    expected = generated_blocks(reproduced.text)
    assert len(expected) == 19 and all(body.strip() for body in expected.values())
    report = tmp_path / "REPRODUCTION.md"
    report.write_text(replace_blocks(reproduced.text, dict.fromkeys(expected, "")))
    figures = tmp_path / "figures"
    args = list(reproduced.args)
    args[args.index("--report") + 1] = str(report)
    args[args.index("--figures") + 1] = str(figures)
    client = MlflowClient(f"sqlite:///{tmp_path / 'fresh-clone' / 'mlflow.db'}")
    cells = client.get_experiment_by_name("sweeps").experiment_id
    before = {r.info.run_id for r in client.search_runs([cells], "tags.kind = 'cell'")}
    baselines = client.get_experiment_by_name("baselines").experiment_id
    imported_baselines = {r.info.run_id for r in client.search_runs([baselines])}
    assert imported_baselines  # random commands' and the scripted chain's evaluations
    # --no-simulate: any evaluation the archive lacked would stop it (MissingEvaluation)
    assert main([*args, "--no-simulate"]) == 0
    # every baseline read back from the archive, none simulated again on this machine
    assert {r.info.run_id for r in client.search_runs([baselines])} == imported_baselines
    assert generated_blocks(report.read_text()) == expected
    for table in ("paper-final.csv", "paper-curves.csv"):  # the same but for the runs' new ids
        ours, theirs = (pd.read_csv(f / table) for f in (figures, reproduced.figures))
        pd.testing.assert_frame_equal(
            ours.drop(columns="run_id", errors="ignore"),
            theirs.drop(columns="run_id", errors="ignore"),
        )
    after = {r.info.run_id for r in client.search_runs([cells], "tags.kind = 'cell'")}
    assert after == before  # nothing trained, every evaluation read back
    # an archive without one of them: --no-simulate stops and says which, the report as it was
    written = report.read_text()
    client.delete_run(sorted(imported_baselines)[0])
    assert main([*args, "--no-simulate"]) == 2
    assert "lacks it" in capsys.readouterr().err
    assert report.read_text() == written


def test_figures_go_where_the_reports_links_point_wherever_the_store_is(
    reproduced, tmp_path, monkeypatch
):
    """With the store elsewhere ($SWARMCOMM_RESULTS), figures land in results/figures beside
    the report, the folder its hand-written links name."""
    reproduced.use(monkeypatch)
    report = tmp_path / "clone" / "REPRODUCTION.md"
    report.parent.mkdir()
    report.write_text(reproduced.text)
    args = list(reproduced.args)
    args[args.index("--report") + 1] = str(report)
    del args[args.index("--figures") : args.index("--figures") + 2]
    assert main([*args, "--no-train"]) == 0
    assert "](results/figures/paper.png)" in (EXPERIMENTS.parent / "REPRODUCTION.md").read_text()
    assert (report.parent / "results" / "figures" / "paper.png").stat().st_size > 1000
    assert not (reproduced.root / "results" / "figures").exists()


def test_an_empty_store_leaves_the_committed_report_and_figures_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    report = tmp_path / "REPRODUCTION.md"
    committed = (EXPERIMENTS.parent / "REPRODUCTION.md").read_text()
    report.write_text(committed)
    figures = tmp_path / "figures"
    figures.mkdir()
    (figures / "paper.png").write_bytes(b"committed")
    args = ["reproduce", "--no-train", "--report", str(report), "--figures", str(figures)]
    assert main(args) == 0
    assert report.read_text() == committed
    assert [p.name for p in figures.iterdir()] == ["paper.png"]
    assert (figures / "paper.png").read_bytes() == b"committed"
    # --force says: rewrite from what the store holds.
    assert main([*args, "--force"]) == 0
    assert "finished runs: 0 of 88" in report.read_text()


def final_returns(client: MlflowClient, variant: str) -> np.ndarray:
    """Each link-obs run's mean return over its last 10 iterations, read straight from MLflow."""
    experiment = client.get_experiment_by_name("sweeps").experiment_id
    query = f"tags.sweep = 'link-obs' and tags.variant = '{variant}' and tags.kind = 'cell'"
    values = []
    for run in client.search_runs([experiment], query):
        history = sorted(
            client.get_metric_history(run.info.run_id, "return_mean"), key=lambda m: m.step
        )
        values.append(np.mean([m.value for m in history[-10:]]))
    return np.array(values)


def check_against_the_store(client: MlflowClient, text: str) -> None:
    """The report's link-obs numbers against an independent computation on the same runs."""
    from scipy.stats import trim_mean, ttest_ind

    finals = {v: final_returns(client, v) for v in ("sensor", "1d", "2d", "2dsp")}
    for row in table_rows(text, "final-link-obs"):
        values = finals[row[0]]
        assert row[2] == f"{values.mean():.1f} ± {values.std(ddof=1):.1f}", row
        assert row[3].split(" [")[0] == f"{trim_mean(values, 0.25):.1f}", row
    claims = {c[1]: c for c in table_rows(text, "claims")}
    _, _, test, verdict, p_holm, statistic, at_plateau = claims["1d beats 2d"]
    assert at_plateau == "yes" or re.fullmatch(r"no: .*(sensor|1d|2d|2dsp) .*", at_plateau)
    one, two = finals["1d"], finals["2d"]
    welch = ttest_ind(one, two, equal_var=False, alternative="greater")
    low, high = ttest_ind(one, two, equal_var=False).confidence_interval(0.95)
    assert test == "1d - 2d > 0"
    p = welch.pvalue
    if np.isnan(p):  # no spread at all (a smoke run's zeros): the difference alone decides
        p, low = float(one.mean() <= two.mean()), one.mean() - two.mean()
        high = low
    assert statistic == (
        f"1d vs 2d: diff {one.mean() - two.mean():.1f} [{low:.1f}, {high:.1f}], "
        + (f"p {p:.3f}" if p >= 0.001 else "p < 0.001")
    )
    adjusted = 0.0 if p_holm == "< 0.001" else float(p_holm)
    assert adjusted >= round(p, 3) - 1e-3  # Holm only raises a p-value
    opposite = ttest_ind(one, two, equal_var=False, alternative="less").pvalue
    if np.isnan(opposite):
        opposite = float(one.mean() >= two.mean())
    expected = (
        "supported" if adjusted < 0.05 else "not supported" if opposite < 0.05 else "inconclusive"
    )
    assert verdict.split("**")[1] == expected


def finals_of(values: dict[tuple[str, str], list[float]], linked: float) -> dict:
    """`final_frames`-shaped frames: per (part, variant) the per-seed final returns."""
    import pandas as pd

    rows = [
        {"part": part, "variant": variant, "seed": seed, "run_id": f"{variant}{seed}", "value": v}
        for (part, variant), seeds in values.items()
        for seed, v in enumerate(seeds)
    ]
    returns = pd.DataFrame(rows)
    return {"return_mean": returns, "linked": returns.assign(value=linked)}


def test_a_supplement_that_includes_a_paper_panel_gets_that_panels_claims():
    from swarmcomm.reproduce import supplement_claims

    high, low = [300.0, 310.0, 320.0, 305.0], [100.0, 110.0, 90.0, 105.0]
    panel = {("link-obs", "sensor"): low, ("link-obs", "1d"): low, ("link-obs", "2d"): low}
    panel[("link-obs", "2dsp")] = high
    claims = {
        c.statement: c.verdict for c in supplement_claims(finals_of(panel, 0.3), ("link-obs",))
    }
    assert claims["2dsp beats 1d and 2d"] == "supported"
    assert claims["1d beats 2d"] == "inconclusive"
    assert "without shortest paths the swarm struggles to link" in claims

    other = {("link-2d-2dsp", "2d"): low, ("link-2d-2dsp", "2dsp"): high}
    claims = supplement_claims(finals_of(other, 0.3), ("link-2d-2dsp",))
    assert [(c.panel, c.statement, c.verdict) for c in claims] == [
        ("link-2d-2dsp", "2dsp beats 2d", "supported")
    ]


def test_a_supplement_that_trains_a_panel_longer_gets_that_panels_claims_under_its_name():
    """``edge-obs-long`` is the edge-obs panel at 400 iterations: the paper's edge-obs claims are
    checked on its runs alone (not on the grid's edge-obs runs beside them)."""
    from swarmcomm.analysis.claims import RANDOM_EDGES
    from swarmcomm.reproduce import supplement_claims

    best, close, far = (
        [6300.0, 6400.0, 6350.0, 6250.0],
        [6000.0, 6100.0, 6050.0, 5950.0],
        [
            3000.0,
            3100.0,
            2900.0,
            3050.0,
        ],
    )
    long = {("edge-obs-long", v): far for v in ("d", "b", "sensor")}
    long |= {("edge-obs-long", "2d"): best, ("edge-obs-long", "1d"): close}
    grid = {("edge-obs", v): far for v in ("2d", "1d", "d", "b", "sensor")}  # 1d is 2d there
    finals = finals_of({**long, **grid}, 0.3)
    finals["edges"] = finals["return_mean"].assign(value=5.0)
    finals[RANDOM_EDGES] = pd.DataFrame({"value": [1.0, 2.0, 1.5, 2.5]})  # random commands'
    claims = {
        (c.panel, c.statement): c.verdict for c in supplement_claims(finals, ("edge-obs-long",))
    }
    assert claims == {
        ("edge-obs-long", "every protocol forms some edges"): "supported",
        ("edge-obs-long", "2d is the best protocol"): "supported",
        ("edge-obs-long", "1d is close to 2d"): "supported",
    }


# The report-spec tutorial's example (docs/tutorials/report.md shows this file).
OTHER_PAPER = (
    Path(__file__).resolve().parents[1] / "docs" / "tutorials" / "examples" / "other_paper.py"
)


def test_another_papers_report_is_a_specification_run_by_the_same_pipeline(
    tmp_path, monkeypatch, capsys
):
    shutil.copy(OTHER_PAPER, tmp_path / "other_paper.py")
    monkeypatch.chdir(tmp_path)  # the module lies in the working directory
    monkeypatch.setattr(sys, "path", list(sys.path))  # restored after: load_spec may add to it
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    report = tmp_path / "OTHER.md"
    args = ["reproduce", "--spec", "other_paper:SPEC", "--budget", "smoke", "--seeds", "1"]
    args += ["--agents", "3", "--episodes", "1", "--workers", "2", "--report", str(report)]
    assert main([*args, "--figures", str(tmp_path / "figures")]) == 0
    text = report.read_text()
    assert text.startswith("# Another paper\n\nHand-written.")
    assert [row[0] for row in table_rows(text, "final-smoke")] == ["2d", "sensor"]
    assert table_rows(text, "claims")[0][:2] == ["smoke", "sensor alone earns nothing"]
    assert [r[0] for r in table_rows(text, "sizes-edge")] == [
        "2d (trained on 10)",
        "random actions",
    ]
    assert (tmp_path / "figures" / "smoke.png").is_file()

    capsys.readouterr()
    assert main(["reproduce", "--spec", "other_paper:NOPE", "--no-train"]) == 2
    assert "--spec 'other_paper:NOPE' cannot be loaded" in capsys.readouterr().err


def test_training_time_counts_iterations_not_the_pauses_between_sittings(store):
    from swarmcomm.reproduce.blocks import training_seconds
    from swarmcomm.runs.tracking import open_store

    client = open_store()
    experiment = client.create_experiment("sweeps")
    day = 86_400_000  # ms
    resumed = client.create_run(experiment, start_time=0)  # stopped overnight, then resumed
    for step in (1, 2, 2, 3):  # the resumed sitting logs its first iteration again
        client.log_metric(resumed.info.run_id, "time_collect_s", 1.0, step=step)
        client.log_metric(resumed.info.run_id, "time_update_s", 2.0, step=step)
    client.set_terminated(resumed.info.run_id, end_time=day)
    other = client.create_run(experiment, start_time=0)
    client.log_metric(other.info.run_id, "time_update_s", 0.5, step=1)
    client.log_metric(other.info.run_id, "return_mean", 100.0, step=1)
    client.set_terminated(other.info.run_id, end_time=10)

    assert training_seconds(client, [resumed.info.run_id, other.info.run_id]) == 3 * 3.0 + 0.5
