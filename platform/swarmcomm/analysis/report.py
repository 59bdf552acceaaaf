"""The reproduction report: markdown tables built from the store, written into marked blocks.

A report file is hand-written prose with generated blocks between markers::

    <!-- BEGIN generated: NAME -->
    ...rewritten by `platform reproduce`...
    <!-- END generated: NAME -->

`replace_blocks` rewrites only what lies between the markers, so the prose around them stays.
"""

import re

import numpy as np
import pandas as pd

from swarmcomm.analysis.claims import Claim, welch
from swarmcomm.analysis.stats import bootstrap_ci, final_performance
from swarmcomm.tasks import get_task

PLATEAU = "last-quarter gain [95 % CI]"
PLATEAU_SHARE = 0.03
"""A curve is at its plateau when its seed-mean gains less than this share of its final value
over the last quarter of its iterations (`plateau_gains`; the report's Statistics says so)."""


def task_metrics(task: str) -> list[tuple[str, str, str]]:
    """The task's declared per-step metrics as (metric, column title, format), in its order."""
    return [(metric.name, metric.label, metric.format) for metric in get_task(task).metrics]


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- BEGIN generated: {name} -->", f"<!-- END generated: {name} -->"


def block(name: str, content: str) -> str:
    """``content`` between the markers of block ``name``."""
    begin, end = _markers(name)
    return f"{begin}\n{content.strip()}\n{end}"


def block_content(text: str, name: str) -> str | None:
    """What lies between block ``name``'s markers in ``text``, or None without the block."""
    begin, end = _markers(name)
    found = re.search(re.escape(begin) + r"(.*?)" + re.escape(end), text, re.DOTALL)
    return found.group(1) if found else None


def replace_blocks(text: str, blocks: dict[str, str]) -> str:
    """``text`` with each named block's content replaced; a block not yet there is appended."""
    for name, content in blocks.items():
        begin, end = _markers(name)
        pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.DOTALL)
        replacement = block(name, content)
        if pattern.search(text):
            text = pattern.sub(lambda _, new=replacement: new, text)
        else:
            text = f"{text.rstrip()}\n\n{replacement}\n"
    return text


def markdown_table(rows: list[dict[str, str]], columns: list[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(str(row.get(c, "")) for c in columns) + " |" for row in rows]
    return "\n".join(lines)


def final_table(finals: dict[str, pd.DataFrame], part: str, variants: list[str], task: str) -> str:
    """One panel's final performance: return mean +/- std, IQM [95 % CI], task metrics.

    Args:
        finals: `final_values` frames by metric name (``return_mean`` and the task's metrics),
            and optionally ``plateau``: `plateau_gains` of the return.
        part: the panel (sweep part), e.g. ``"edge-obs"``; variants: its rows, in this order;
        task: the panel's task (which metrics to show).
    """
    returns = finals["return_mean"][finals["return_mean"].part == part]
    order = {variant: index for index, variant in enumerate(variants)}
    returns = returns.sort_values("variant", key=lambda v: v.map(order), kind="stable")
    metrics = task_metrics(task)
    rows = []
    for _, perf in final_performance(returns).iterrows():
        row = {
            "variant": perf.variant,
            "seeds": int(perf.seeds),
            "return (mean ± std)": f"{perf['mean']:.1f} ± {spread_text(perf['std'])}",
            "IQM [95 % CI]": f"{perf.iqm:.1f} [{perf.iqm_ci_low:.1f}, {perf.iqm_ci_high:.1f}]",
        }
        for metric, title, fmt in metrics:
            frame = finals.get(metric)
            if frame is None:
                continue
            values = frame[(frame.part == part) & (frame.variant == perf.variant)]["value"]
            row[title] = fmt.format(values.mean()) if len(values) else "n/a"
        if "plateau" in finals:
            row[PLATEAU] = plateau_text(finals["plateau"], part, perf.variant)
        rows.append(row)
    columns = ["variant", "seeds", "return (mean ± std)", "IQM [95 % CI]"]
    columns += [title for metric, title, _ in metrics if metric in finals]
    columns += [PLATEAU] if "plateau" in finals else []
    return markdown_table(rows, columns)


def plateau_text(plateau: pd.DataFrame, part: str, variant: str) -> str:
    """ "+1.2 % [-0.8, +3.1]": the seed-mean's fitted rise over the last quarter of training as
    a share of the final value (`plateau_gains`), with its bootstrap CI over seeds."""
    rows = plateau[(plateau.part == part) & (plateau.variant == variant)]
    if rows.empty:
        return ""
    row = rows.iloc[0]
    if np.isnan(row.share):  # a final value of zero (or too few iterations)
        return "n/a"
    return f"{row.share:+.1%} [{100 * row.share_low:+.1f}, {100 * row.share_high:+.1f}]"


def claims_table(claims: list[Claim], plateau: pd.DataFrame | None = None) -> str:
    """One row per claim: its test, verdict (with what else the numbers say), Holm-adjusted p
    and the statistics of its comparisons; with ``plateau`` (`plateau_gains`), whether its
    panel's curves are all at their plateau (`plateau_status`): a verdict is the plateau's only
    where they are."""
    rows = [
        {
            "panel": c.panel,
            "claim": c.statement,
            "test": c.test,
            "verdict": f"**{c.verdict}**" + (f" ({c.note})" if c.note else ""),
            "p (Holm)": "" if np.isnan(c.p_holm) else p_text(c.p_holm),
            "statistic": c.evidence,
            AT_PLATEAU: "" if plateau is None else plateau_status(plateau, c.panel),
        }
        for c in claims
    ]
    columns = ["panel", "claim", "test", "verdict", "p (Holm)", "statistic"]
    return markdown_table(rows, columns + ([AT_PLATEAU] if plateau is not None else []))


AT_PLATEAU = "panel at plateau"


def plateau_status(plateau: pd.DataFrame, part: str) -> str:
    """ "yes" when every curve of panel ``part`` gains less than `PLATEAU_SHARE` of its final
    value over its last quarter; else "no: " and the curves that do not (with their gain, or
    "n/a" where it has none to show); "n/a" for a panel without curves."""
    rows = plateau[plateau.part == part]
    if rows.empty:
        return "n/a"
    rising = [
        f"{row.variant} {'n/a' if np.isnan(row.share) else f'{row.share:+.1%}'}"
        for row in rows.itertuples()
        if not row.share < PLATEAU_SHARE
    ]
    return "yes" if not rising else "no: " + ", ".join(rising)


def std_text(values: np.ndarray) -> str:
    """The sample standard deviation over seeds (``ddof=1``), "n/a" for a single seed."""
    return spread_text(values.std(ddof=1) if len(values) > 1 else float("nan"))


def spread_text(std: float) -> str:
    """A standard deviation to one decimal, "n/a" where there is none (one seed: nan)."""
    return f"{std:.1f}" if np.isfinite(std) else "n/a"


def p_text(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def swarm_size_table(trained: pd.DataFrame, random: pd.DataFrame, task: str) -> str:
    """Trained policies (mean +/- std over seeds) and random actions on every swarm size.

    Args:
        trained: rows part, variant, seed, agents, return_mean and the task's metrics, and
            optionally ``trained_on``, the swarm sizes each policy trained on (default 10).
        random: rows agents, return_mean and the task's metrics (one batch of episodes).
    """
    metrics = task_metrics(task)
    rows = []
    for (variant, agents), group in trained.groupby(["variant", "agents"], sort=False):
        values = group["return_mean"].to_numpy()
        trained_on = group["trained_on"].iloc[0] if "trained_on" in group else "10"
        row = {
            "policy": f"{variant} (trained on {trained_on})",
            "robots": int(agents),
            "seeds": len(values),
            "return (mean ± std)": f"{values.mean():.1f} ± {std_text(values)}",
            "beats random": "yes" if _beats_random(group, random) else "no",
        }
        for metric, title, fmt in metrics:
            row[title] = fmt.format(group[metric].mean())
        rows.append(row)
    for _, base in random.iterrows():
        row = {
            "policy": "random actions",
            "robots": int(base.agents),
            "seeds": "-",
            "return (mean ± std)": f"{base.return_mean:.1f} ± {base.return_std:.1f}",
            "beats random": "",
        }
        for metric, title, fmt in metrics:
            row[title] = fmt.format(base[metric])
        rows.append(row)
    columns = ["policy", "robots", "seeds", "return (mean ± std)"]
    columns += [title for _, title, _ in metrics] + ["beats random"]
    return markdown_table(rows, columns)


MEASURES = (  # evaluation's measures: (name, title, format)
    ("success", "success (mean ± std)", "{:.0%}"),
    ("spread", "spread (m)", "{:.3f}"),
    ("coverage", "coverage", "{:.0%}"),
)


def measures_table(
    trained: pd.DataFrame, random: dict[str, np.ndarray], variants: list[str]
) -> str:
    """Each variant's final policies (mean actions) against random commands on the training
    swarm size: task success per episode, spread and coverage (`episode_values`).

    Args:
        trained: rows variant, seed and the measures (each the mean over a run's episodes).
        random: the random commands' per-episode values of the same evaluation.
        variants: the rows, in this order.
    """
    names = [(m, t, f) for m, t, f in MEASURES if m in trained.columns and m in random]
    rows = []
    for variant in variants:
        group = trained[trained.variant == variant]
        if group.empty:
            continue
        row = {"policy": variant, "seeds": len(group)}
        for metric, title, fmt in names:
            values = group[metric].to_numpy(dtype=float)
            spread = f" ± {fmt.format(values.std(ddof=1))}" if len(values) > 1 else ""
            row[title] = fmt.format(values.mean()) + spread
            if metric != "success" and len(values) > 1:
                c = welch(values, random[metric])
                row[f"{metric} − random [95 % CI]"] = (
                    f"{c.difference:+.3f} [{c.ci_low:+.3f}, {c.ci_high:+.3f}]"
                )
        rows.append(row)
    base = {"policy": "random commands", "seeds": f"{len(random['return'])} episodes"}
    for metric, title, fmt in names:
        base[title] = fmt.format(random[metric].mean())
    rows.append(base)
    columns = ["policy", "seeds"]
    for metric, title, _ in names:
        columns.append(title)
        if metric != "success":
            columns.append(f"{metric} − random [95 % CI]")
    return markdown_table(rows, columns)


def beats_random_everywhere(trained: pd.DataFrame, random: pd.DataFrame) -> bool:
    """Does every trained variant's return CI (over seeds) lie above random at every size?"""
    groups = trained.groupby(["variant", "agents"])
    return bool(len(trained)) and all(_beats_random(group, random) for _, group in groups)


def _beats_random(group: pd.DataFrame, random: pd.DataFrame) -> bool:
    """One variant at one size: the bootstrap CI of its mean return lies above random's."""
    base = random[random.agents == group["agents"].iloc[0]]["return_mean"]
    low, _ = bootstrap_ci(group["return_mean"].to_numpy())
    return bool(len(base)) and low > float(base.iloc[0])


def duration(seconds: float) -> str:
    if not np.isfinite(seconds):
        return "n/a"
    hours, rest = divmod(int(round(seconds)), 3600)
    return f"{hours} h {rest // 60:02d} min" if hours else f"{rest // 60} min {rest % 60:02d} s"


def config_changes(config: dict, baseline: dict) -> str:
    """``field=value`` for each field but the seed where ``config`` differs from ``baseline``."""
    changed = [
        f"{name}={value}"
        for name, value in config.items()
        if name != "seed" and baseline.get(name) != value
    ]
    return ", ".join(changed) or "(the baseline)"


def ablation_table(
    finals: dict[str, pd.DataFrame],
    part: str,
    variants: list[str],
    baseline: str,
    changes: dict[str, str],
    evaluation: pd.DataFrame,
    task: str,
) -> str:
    """Every arm of an ablation sweep next to its baseline, at equal experience.

    Args:
        finals: `final_values` frames by metric (``return_mean``, the task's metrics,
            ``explained_variance``, ``policy_std``) and ``plateau`` (`plateau_gains`).
        changes: per variant, what it changes (see `config_changes`).
        evaluation: rows variant, seed, return_mean and the task's metrics of each run's mean
            actions on fresh placements (the training swarm size).
    """
    returns = finals["return_mean"][finals["return_mean"].part == part]
    base = returns[returns.variant == baseline]["value"].to_numpy()
    metrics = task_metrics(task)
    eval_metric, eval_title, eval_fmt = (
        metrics[0] if metrics else ("return_mean", "return", "{:.1f}")
    )
    rows = []
    for variant in variants:
        values = returns[returns.variant == variant]["value"].to_numpy()
        if not len(values):
            continue
        row = {
            "arm": variant,
            "changes": changes.get(variant, ""),
            "seeds": len(values),
            "return (mean ± std)": f"{values.mean():.1f} ± {std_text(values)}",
        }
        if variant != baseline and len(base) > 1 and len(values) > 1:
            diff = welch(values, base)
            row[f"vs {baseline} [95 % CI]"] = (
                f"{diff.difference:+.1f} [{diff.ci_low:+.1f}, {diff.ci_high:+.1f}]"
            )
        for metric, title, fmt in [
            (eval_metric, eval_title, eval_fmt),
            ("explained_variance", "expl. var.", "{:.2f}"),
            ("policy_std", "std", "{:.2f}"),
        ]:
            frame = finals.get(metric, pd.DataFrame(columns=["part", "variant", "value"]))
            picked = frame[(frame.part == part) & (frame.variant == variant)]["value"]
            row[title] = fmt.format(picked.mean()) if len(picked) else "n/a"
        evaluated = evaluation[evaluation.variant == variant] if len(evaluation) else evaluation
        if len(evaluated):
            row["mean actions: return"] = f"{evaluated['return_mean'].mean():.1f}"
            row[f"mean actions: {eval_title}"] = eval_fmt.format(evaluated[eval_metric].mean())
        if "plateau" in finals:
            row[PLATEAU] = plateau_text(finals["plateau"], part, variant)
        rows.append(row)
    columns = ["arm", "changes", "seeds", "return (mean ± std)", f"vs {baseline} [95 % CI]"]
    columns += [eval_title, "expl. var.", "std", "mean actions: return"]
    columns += [f"mean actions: {eval_title}"] + ([PLATEAU] if "plateau" in finals else [])
    return markdown_table(rows, columns)


DEPARTED_METRICS = {"policy_std": "policy's std", "return_mean": "training return"}


def departures_text(parted: dict[str, pd.DataFrame], baseline: str) -> str:
    """Where each arm's seeds part from ``baseline``'s, one sentence per metric (`departures`
    frames by metric: the policy's std, a float every update changes, then the return)."""
    sentences = []
    for metric, frame in parted.items():
        if frame.empty:  # no arm but the baseline has finished runs
            continue
        arms = []
        for variant, group in frame.groupby("variant", sort=False):
            seeds = ", ".join(
                f"seed {int(row.seed)} "
                + ("never" if pd.isna(row.step) else f"at iteration {int(row.step)}")
                for row in group.itertuples()
            )
            arms.append(f"{variant}: {seeds}")
        sentences.append(
            f"The first iteration where a seed's {DEPARTED_METRICS.get(metric, metric)} differs "
            f"at all from the `{baseline}` run of the same seed: {'; '.join(arms)}."
        )
    return " ".join(sentences)


def bounds_table(rows: list[dict[str, float]], task: str) -> str:
    """Reference controllers on several swarm sizes: rows controller, agents, metrics."""
    metrics = task_metrics(task)
    spread = "return (mean ± std over episodes)"
    lines = []
    for row in rows:
        line = {
            "controller": row["controller"],
            "robots": int(row["agents"]),
            spread: f"{row['return_mean']:.1f} ± {row['return_std']:.1f}",
        }
        for metric, title, fmt in metrics:
            line[title] = fmt.format(row[metric])
        lines.append(line)
    columns = ["controller", "robots", spread]
    return markdown_table(lines, columns + [title for _, title, _ in metrics])


def weight_sharing_table(record: dict) -> str:
    """`benchmarks/weight_sharing.py`'s record: per history, the shared network against the
    concatenated one (parameters, multiply-adds per decision, times on the recorded CPU)."""
    rows = {(r["history"], r["network"]): r for r in record["rows"]}
    lines = []
    for history in sorted({h for h, _ in rows}):
        shared, concat = rows[(history, "history")], rows[(history, "history-concat")]
        lines.append(
            {
                "history": history,
                "parameters: shared / concatenated": (
                    f"{shared['parameters']:,} / {concat['parameters']:,} "
                    f"({concat['parameters'] / shared['parameters']:.1f}x)"
                ),
                "multiply-adds per decision": (
                    f"{shared['multiply_adds_per_decision']:,} / "
                    f"{concat['multiply_adds_per_decision']:,}"
                ),
                "one control step (ms)": (
                    f"{shared['step_inference_ms']:.2f} / {concat['step_inference_ms']:.2f}"
                ),
                f"forward + backward, {record['train_windows']:,} windows (ms)": (
                    f"{shared['train_pass_ms']:.1f} / {concat['train_pass_ms']:.1f}"
                ),
            }
        )
    columns = list(lines[0]) if lines else []
    note = (
        f"\n\nMeasured by `{record['benchmark']}` on one core of {record['cpu']} (torch "
        f"{record['torch']}; load average {record.get('load_average', 'n/a')} on "
        f"{record.get('cores', 'n/a')} cores as it started); pairs of {record['pair_dim']} values "
        f"(edge task, 2d); a control step is {record['step_windows']} windows (16 arenas x 10 "
        f"robots). The counts are exact; the times are one machine's, and the ratios travel "
        f"better than the milliseconds."
    )
    return markdown_table(lines, columns) + note
