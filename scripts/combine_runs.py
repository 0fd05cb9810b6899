"""One comparison table and figure over run directories from different commands (the
on-policy learners' own runs beside an off-policy comparison's): compare.md/.csv and
curves.png in OUT, a row and a curve per run, named after its directory; the env-steps
axis is logarithmic where the budgets differ by more than 4x.

    python scripts/combine_runs.py OUT RUN_DIR [RUN_DIR ...]
"""
import sys
from pathlib import Path

from cosil_jax.tools import compare


def main(out: str, run_dirs: list[str]) -> None:
    records = [compare.read_run(Path(d)) for d in run_dirs]
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    import cosil_jax as cj

    env_name = cj.load_config(Path(run_dirs[0]) / "config.yaml").env.name
    metric = compare.metric_for(env_name)
    table_md, _ = compare.write_table(records, out_dir, metric)
    budgets = [int(r.env_steps[-1]) for r in records]
    compare.plot_curves(records, out_dir / "curves.png", metric, title=env_name, log_x=max(budgets) > 4 * min(budgets))
    print(table_md.read_text())


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
