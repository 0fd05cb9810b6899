"""Side-by-side comparison of finished runs: a table and a learning-curve figure.

A run directory (written by `cosil train` or `cosil compare`) holds run.json (the seeds),
seed_<i>/metrics.csv (one row per evaluation) and, once finished, summary.json (wall
time). Tables report the final evaluation over seeds (mean and std); figures draw the
mean over seeds with a band of +-1 std, as the paper's figures do.
"""
import csv
import json
from pathlib import Path
from typing import NamedTuple, Optional, Sequence

import numpy as np

from cosil_jax.envs import env_spec


class RunRecord(NamedTuple):
    name: str
    seeds: list
    env_steps: np.ndarray  # [E], evaluation points of the first seed
    success: np.ndarray  # [S, E]
    returns: np.ndarray  # [S, E]
    wall_seconds: Optional[float]
    episodes: Optional[np.ndarray] = None  # [S, E] collected by each evaluation, warm-up's included; where recorded


def metric_for(env_name: str) -> str:
    """'success' for domains with a success flag, else 'return'."""
    return "success" if getattr(env_spec(env_name), "reports_success", True) else "return"


def read_run(run_dir: Path) -> RunRecord:
    run_dir = Path(run_dir)
    seeds = json.loads((run_dir / "run.json").read_text())["seeds"]
    rows = []
    for seed in seeds:
        with open(run_dir / f"seed_{seed}" / "metrics.csv") as handle:
            rows.append(list(csv.DictReader(handle)))
    n = min(len(r) for r in rows)  # an interrupted run may have fewer rows in some seeds
    if n == 0:
        raise ValueError(f"{run_dir}: no evaluation recorded yet")

    def column(name):
        return np.array([[float(row[name]) for row in r[:n]] for r in rows])

    summary_path = run_dir / "summary.json"
    wall = json.loads(summary_path.read_text())["wall_seconds"] if summary_path.is_file() else None
    episodes = column("episodes") if all("episodes" in r[0] for r in rows) else None
    return RunRecord(run_dir.name, seeds, column("env_steps")[0], column("eval/success"), column("eval/return"), wall,
                     episodes)


def at_episodes(record: RunRecord, episodes: int, metric: str) -> list:
    """Per seed, (env steps, episodes, score) at its first evaluation with at least
    `episodes` episodes collected, or None where it never got there.

    Why: a budget counted in episodes (the reference's N iterations of one episode each)
    is N x the step limit env steps only where episodes run to the limit; where they end
    early (Bumps-1D's push), N episodes take each algorithm its own env steps."""
    if record.episodes is None:
        raise ValueError(f"{record.name}: its metrics.csv has no episodes column")
    scores = scores_of(record, metric)
    points = []
    for s in range(len(record.seeds)):
        reached = np.flatnonzero(record.episodes[s] >= episodes)
        points.append(None if reached.size == 0 else
                      (float(record.env_steps[reached[0]]), int(record.episodes[s, reached[0]]),
                       float(scores[s, reached[0]])))
    return points


def scores_of(record: RunRecord, metric: str) -> np.ndarray:
    """[S, E]: the record's success or return at every evaluation, per `metric`."""
    return record.success if metric == "success" else record.returns


def _final(record: RunRecord, metric: str) -> np.ndarray:
    return scores_of(record, metric)[:, -1]


def table_rows(records: Sequence[RunRecord], metric: str, label: str = "algorithm") -> list[dict]:
    """Per record: the final evaluation (mean, std and values over seeds) and all points
    (each seed's mean over its evaluations, then mean and std over seeds: a run that
    peaks and falls back scores lower than one that holds)."""
    rows = []
    for r in records:
        final = _final(r, metric)
        every = scores_of(r, metric).mean(axis=1)
        rows.append({
            label: r.name,
            "seeds": len(r.seeds),
            "env_steps": int(r.env_steps[-1]),
            f"final_{metric}_mean": float(final.mean()),
            f"final_{metric}_std": float(final.std()),
            f"final_{metric}_per_seed": " ".join(f"{x:.2f}" for x in final),
            f"all_points_{metric}_mean": float(every.mean()),
            f"all_points_{metric}_std": float(every.std()),
        })
        if metric != "return":  # else the same column twice
            rows[-1].update({"final_return_mean": float(r.returns[:, -1].mean()),
                             "final_return_std": float(r.returns[:, -1].std())})
        rows[-1]["wall_seconds"] = None if r.wall_seconds is None else round(r.wall_seconds, 1)
        # All seeds' env steps (warm-up included) per second of the whole run, compile
        # included: what on-policy learners trade samples for.
        rows[-1]["env_steps_per_second"] = (None if not r.wall_seconds
                                            else round(len(r.seeds) * int(r.env_steps[-1]) / r.wall_seconds, 1))
    return rows


def write_table(records: Sequence[RunRecord], out_dir: Path, metric: str, label: str = "algorithm",
                stem: str = "comparison") -> tuple[Path, Path]:
    """<stem>.md and <stem>.csv in out_dir, a row per record named in the `label` column."""
    out_dir = Path(out_dir)
    rows = table_rows(records, metric, label)
    csv_path = out_dir / f"{stem}.csv"
    with open(csv_path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with_return = metric != "return"
    header = [label, "seeds", "env steps", f"final eval {metric} (mean ± std)", "per seed", "all points (mean ± std)"]
    header += ["final return (mean ± std)"] * with_return + ["wall", "env steps/s (all seeds)"]
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in rows:
        cells = [row[label], row["seeds"], row["env_steps"],
                 f"{row[f'final_{metric}_mean']:.2f} ± {row[f'final_{metric}_std']:.2f}", row[f"final_{metric}_per_seed"],
                 f"{row[f'all_points_{metric}_mean']:.2f} ± {row[f'all_points_{metric}_std']:.2f}"]
        if with_return:
            cells.append(f"{row['final_return_mean']:.2f} ± {row['final_return_std']:.2f}")
        cells.append("-" if row["wall_seconds"] is None else f"{row['wall_seconds'] / 60:.1f} min")
        cells.append("-" if row["env_steps_per_second"] is None else f"{row['env_steps_per_second']:.0f}")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    md_path = out_dir / f"{stem}.md"
    md_path.write_text("\n".join(lines) + "\n")
    return md_path, csv_path


def plot_curves(records: Sequence[RunRecord], path: Path, metric: str, title: str = "", log_x: bool = False) -> Path:
    """Mean evaluation curve per algorithm with a +-1 std band over seeds, as a PNG.
    log_x: a logarithmic env-steps axis, for runs whose budgets differ by orders of
    magnitude (on-policy beside off-policy)."""
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for r in records:
        values = scores_of(r, metric)
        mean, std = values.mean(axis=0), values.std(axis=0)
        (line,) = ax.plot(r.env_steps, mean, label=r.name, linewidth=1.8)
        ax.fill_between(r.env_steps, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("env steps")
    if log_x:
        ax.set_xscale("log")
    ax.set_ylabel(f"evaluation {metric}")
    if metric == "success":
        ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
