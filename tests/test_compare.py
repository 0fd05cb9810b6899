"""`cosil compare`: every baseline through the training loop, the table and the figure."""
import csv
import json

import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax import cli
from cosil_jax.tools import compare
from tests.conftest import TINY

SETS = [f"--set={k}={v}" for k, v in TINY.items()]
# Every baseline, in two comparisons: each is a module fixture of its own, so the slow
# tier's two workers build them side by side (tests/conftest.py groups by fixture).
FIRST, SECOND = "bc,dagger,bc2sac", "bc_sac,advisor,td3"


def _rows(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def _compare(tmp_path_factory, algos):
    out = tmp_path_factory.mktemp("compare")
    code = cli.main(["compare", "car_flag", "--algos", algos, "--seeds", "2", "--no-progress",
                     "--out", str(out), *SETS, "--set=algo.p_bc=0.75"])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    return _compare(tmp_path_factory, FIRST)


@pytest.fixture(scope="module")
def second_comparison(tmp_path_factory):
    return _compare(tmp_path_factory, SECOND)


def _assert_table_reports_the_final_evaluations(comparison, algos):
    table = {row["algorithm"]: row for row in _rows(comparison / "comparison.csv")}
    assert list(table) == algos.split(",")
    for algo, row in table.items():
        finals = [float(_rows(comparison / algo / f"seed_{s}" / "metrics.csv")[-1]["eval/success"]) for s in (0, 1)]
        assert int(row["seeds"]) == 2
        assert float(row["final_success_mean"]) == pytest.approx(np.mean(finals))
        assert float(row["final_success_std"]) == pytest.approx(np.std(finals))
        # 320 training steps after a warm-up of 2 envs x one 160-step episode.
        assert int(row["env_steps"]) == 640
        wall = json.loads((comparison / algo / "summary.json").read_text())["wall_seconds"]
        assert float(row["env_steps_per_second"]) == pytest.approx(2 * 640 / wall, abs=0.051)  # rounded to 0.1
    md = (comparison / "comparison.md").read_text()
    assert all(f"| {algo} | 2 | 640 |" in md for algo in table)
    png = (comparison / "curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.slow
def test_table_reports_the_final_evaluation_of_each_algorithm(comparison):
    _assert_table_reports_the_final_evaluations(comparison, FIRST)


@pytest.mark.slow
def test_the_other_baselines_table_too(second_comparison):
    _assert_table_reports_the_final_evaluations(second_comparison, SECOND)


@pytest.mark.slow
def test_bc2sac_and_bc_record_their_own_terms(comparison):
    first, second = _rows(comparison / "bc2sac" / "seed_0" / "metrics.csv")
    # p_BC 0.75 of 320 steps; updates follow each 4-step iteration. The first period's 40
    # iterations all end before 240 steps; in the second, those ending at 164..236 (19 of 40) do.
    assert float(first["train/imitation_weight"]) == pytest.approx(1.0)
    assert float(second["train/imitation_weight"]) == pytest.approx(19 / 40)
    bc = _rows(comparison / "bc" / "seed_0" / "metrics.csv")[0]
    assert "train/critic_loss" not in bc and np.isfinite(float(bc["train/divergence"]))


@pytest.mark.slow
def test_advisor_and_td3_record_their_own_terms(second_comparison):
    advisor = _rows(second_comparison / "advisor" / "seed_1" / "metrics.csv")[-1]
    assert 0.0 <= float(advisor["train/imitation_weight"]) <= 1.0
    assert np.isfinite(float(advisor["train/il_divergence"]))
    assert "train/alpha" not in _rows(second_comparison / "td3" / "seed_0" / "metrics.csv")[0]


@pytest.mark.slow
def test_finished_algorithms_are_reused_only_for_the_same_config(comparison, capsys):
    before = (comparison / "bc" / "seed_0" / "metrics.csv").read_bytes()
    args = ["compare", "car_flag", "--algos", "bc,bc2sac", "--no-progress", "--out", str(comparison), *SETS,
            "--set=algo.p_bc=0.75"]
    assert cli.main([*args, "--seeds", "2"]) == 0
    assert "bc: reusing" in capsys.readouterr().out
    # Other seeds or another setting: an error, and the finished runs stay as they were.
    assert cli.main([*args, "--seeds", "3"]) == 2
    assert cli.main([*args, "--seeds", "2", "--set=train.batch_size=8"]) == 2
    assert "another config or other seeds" in capsys.readouterr().err
    assert (comparison / "bc" / "seed_0" / "metrics.csv").read_bytes() == before


@pytest.mark.slow
def test_an_unfinished_algorithm_without_a_saved_state_is_an_error_not_retrained(comparison, tmp_path, capsys):
    # A run that stopped before saving any training state cannot be continued: an error
    # that says so, and its files stay. (Resuming itself is tested in test_resume.py.)
    import shutil

    out = tmp_path / "cmp"
    shutil.copytree(comparison / "bc", out / "bc")
    (out / "bc" / "summary.json").unlink()
    before = (out / "bc" / "seed_1" / "metrics.csv").read_bytes()
    code = cli.main(["compare", "car_flag", "--algos", "bc", "--seeds", "2", "--no-progress", "--out", str(out),
                     *SETS, "--set=algo.p_bc=0.75"])
    captured = capsys.readouterr()
    assert code == 2 and "bc: continuing the unfinished run" in captured.out
    assert "no training state that all seeds saved" in captured.err
    assert (out / "bc" / "seed_1" / "metrics.csv").read_bytes() == before


def test_missing_config_names_the_available_ones(tmp_path, capsys):
    assert cli.main(["compare", "bumps_1d", "--algos", "cosil,td3", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no config for td3" in err and "advisor, bc, bc2sac" in err
    assert not any(tmp_path.iterdir())  # nothing started


def test_table_and_curves_from_hand_written_runs(tmp_path):
    for name, values in {"a": [[0.0, 0.5], [0.5, 1.0]], "b": [[0.2, 0.2], [0.2, 0.6]]}.items():
        for seed, curve in enumerate(values):
            d = tmp_path / name / f"seed_{seed}"
            d.mkdir(parents=True)
            with open(d / "metrics.csv", "w") as handle:
                handle.write("env_steps,eval/return,eval/success\n")
                for step, v in zip((100, 200), curve):
                    handle.write(f"{step},{v - 1},{v}\n")
        (tmp_path / name / "run.json").write_text('{"seeds": [0, 1]}')
    records = [compare.read_run(tmp_path / n) for n in "ab"]
    rows = compare.table_rows(records, "success")
    assert rows[0]["final_success_mean"] == pytest.approx(0.75) and rows[0]["final_success_std"] == pytest.approx(0.25)
    assert rows[1]["final_success_mean"] == pytest.approx(0.4) and rows[1]["final_return_mean"] == pytest.approx(-0.6)
    # All points: each seed's mean over its evaluations (a: 0.25 and 0.75; b: 0.2 and 0.4).
    assert rows[0]["all_points_success_mean"] == pytest.approx(0.5) and rows[0]["all_points_success_std"] == pytest.approx(0.25)
    assert rows[1]["all_points_success_mean"] == pytest.approx(0.3) and rows[1]["all_points_success_std"] == pytest.approx(0.1)
    compare.plot_curves(records, tmp_path / "c.png", "success")
    assert (tmp_path / "c.png").stat().st_size > 5_000
    # A domain without a success flag reports its return once, not in two equal columns.
    md, _ = compare.write_table(records, tmp_path, "return")
    header, _, first = md.read_text().splitlines()[:3]
    assert header.count("return") == 1 and first.startswith("| a | 2 | 200 | -0.25 ± 0.25 | -0.50 0.00 |")


def test_a_run_is_read_at_its_first_evaluation_past_an_episode_count(tmp_path):
    # Seed 0's episodes end soon (40 by its second evaluation), seed 1's late (35 by its
    # third): at 35 episodes seed 0 is read at 200 env steps, seed 1 at 300.
    for seed, rows in enumerate([[(100, 10, 0.1), (200, 40, 0.5), (300, 90, 0.9)],
                                 [(100, 5, 0.0), (200, 20, 0.2), (300, 35, 0.6)]]):
        d = tmp_path / "a" / f"seed_{seed}"
        d.mkdir(parents=True)
        (d / "metrics.csv").write_text("env_steps,episodes,eval/return,eval/success\n" +
                                       "".join(f"{t},{e},{v - 1},{v}\n" for t, e, v in rows))
    (tmp_path / "a" / "run.json").write_text('{"seeds": [0, 1]}')
    record = compare.read_run(tmp_path / "a")
    assert compare.at_episodes(record, 35, "success") == [(200.0, 40, 0.5), (300.0, 35, 0.6)]
    assert compare.at_episodes(record, 40, "return") == [(200.0, 40, -0.5), None]  # seed 1 never got there


def test_the_paper_list_is_its_main_comparison_with_td3_on_continuous_actions():
    from cosil_jax.tools.paper import paper_algorithms

    main = ["cosil", "bc", "dagger", "sac", "bc2sac", "bc_sac", "advisor"]
    assert paper_algorithms("bumps_1d") == paper_algorithms("minigrid_memory") == main
    assert paper_algorithms("car_flag") == paper_algorithms("lunarlander_v") == main + ["td3"]


# The reference's runs (appendix G): iterations of one episode each, at the episode's step
# limit; 1 env; 1 update per env step, 0.2 on LunarLander and Block-Picking. Minigrid's is
# this project's choice (1000 episodes), as its configs say.
REFERENCE = {"car_flag": (1000, 1.0), "bumps_1d": (500, 1.0), "bumps_2d": (1000, 1.0),
             "minigrid_memory": (1000, 1.0), "minigrid_crossing": (1000, 1.0),
             "lunarlander_p": (500, 0.2), "lunarlander_v": (500, 0.2), "block_picking": (2000, 0.2)}


@pytest.mark.parametrize("domain", sorted(REFERENCE))
def test_budgets_keep_the_reference_rate_and_the_reference_one_is_the_configs_own(domain):
    from cosil_jax.envs import env_spec
    from cosil_jax.tools.paper import budget_overrides

    iterations, rate = REFERENCE[domain]
    reference = budget_overrides(domain, "sac", "reference")
    assert reference["train.total_env_steps"] == iterations * env_spec(domain).max_episode_steps
    machine = budget_overrides(domain, "sac", "machine")
    for budget in (reference, machine):
        assert (budget["train.num_envs"], budget["train.updates_per_step"]) == (1, rate)
        # A whole number of updates per iteration, and evaluations that divide the run.
        assert budget["train.steps_per_iteration"] * rate == 1
        assert budget["train.total_env_steps"] % budget["train.eval_every"] == 0
    assert 4 <= machine["train.total_env_steps"] // machine["train.eval_every"] <= 8
    assert machine["train.total_env_steps"] < reference["train.total_env_steps"]
    # The configs hold the reference's settings; on-policy learners keep their own budget.
    cfg = cj.load_config(f"configs/{domain}/cosil.yaml", reference)
    assert cfg.to_dict() == cj.load_config(f"configs/{domain}/cosil.yaml").to_dict()
    assert budget_overrides(domain, "ppo", "machine") == {}
    # VRM takes the budget's env steps at its own rate, which every budget's period fits.
    if not env_spec(domain).discrete:
        vrm = budget_overrides(domain, "vrm", "machine")
        assert vrm == {k: machine[k] for k in ("train.total_env_steps", "train.eval_every")}
        assert cj.load_config(f"configs/{domain}/vrm.yaml", vrm).train.updates_per_step == 1.0


def test_compare_without_algos_runs_the_paper_list_at_the_machine_budget(tmp_path, capsys):
    (tmp_path / "cosil").mkdir()
    (tmp_path / "cosil" / "notes.txt").write_text("not a run")  # stops it before any training
    assert cli.main(["compare", "bumps_1d", "--out", str(tmp_path), "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert "bumps_1d: cosil, bc, dagger, sac, bc2sac, bc_sac, advisor at the machine budget, 4 seeds each" in captured.out
    assert "is not a run directory" in captured.err
    assert (tmp_path / "cosil" / "notes.txt").read_text() == "not a run"
    with pytest.raises(SystemExit):
        cli.main(["compare", "bumps_1d", "--budget", "paper", "--out", str(tmp_path)])
    assert "invalid choice: 'paper'" in capsys.readouterr().err


def test_every_process_reads_a_runs_state_before_process_0_writes_in_it(tmp_path, monkeypatch):
    # In the one-process-per-core layout every process reads each run directory's state,
    # and process 0 starts writing a new run at once: a process that reads later must
    # still find it new, not half written ("not a run directory", as a Bumps-1D
    # comparison ended when its six finished runs were reused at different speeds).
    from cosil_jax.cli import comparisons, run_dirs
    from cosil_jax.tools import launch

    seen_by_the_other_process = []
    real_status = run_dirs.run_status
    cfg_of = {}

    def status(run_dir, cfg, num_seeds):
        cfg_of[run_dir.name] = (cfg, num_seeds)
        return real_status(run_dir, cfg, num_seeds)

    def barrier(name):  # where the other process, slower, reads the state itself
        run_dir = tmp_path / name.removeprefix("status_of_")
        seen_by_the_other_process.append(real_status(run_dir, *cfg_of[run_dir.name]))

    def process_0_starts(run_dir, status, cfg, *args, **kwargs):
        run_dirs.write_run_record(run_dirs.new_run_dir(run_dir), cfg, [0], "x")  # as start_run begins
        return 1  # and stops the comparison there

    monkeypatch.setattr(run_dirs, "run_status", status)
    monkeypatch.setattr(launch, "wait_for_every_process", barrier)
    monkeypatch.setattr(comparisons, "continue_or_start", process_0_starts)
    assert cli.main(["compare", "bumps_1d", "--algos", "bc", "--seeds", "1", "--no-progress",
                     "--out", str(tmp_path)]) == 1
    assert seen_by_the_other_process == ["new"]
    assert (tmp_path / "bc" / "run.json").is_file()
