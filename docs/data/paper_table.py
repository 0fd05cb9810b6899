#!/usr/bin/env python3
"""The paper's main comparison as one table, computed from the records under docs/data/.

    python3 docs/data/paper_table.py            # rewrites the table in the three files below
    python3 docs/data/paper_table.py --add Bumps-1D dagger runs/b1d_ref/dagger

It writes docs/data/paper_table.md, and the part between the markers
<!-- paper table: made by docs/data/paper_table.py --> and <!-- end of the paper table -->
of docs/results.md (with the commands that made the records) and of README.md (without
them); links are relative to each file. Running it again changes nothing.

Each cell: the last row of every seed's metrics.csv (eval/success, or eval/return on
LunarLander), mean ± std over the seeds (population std, as the results pages' tables), then
(env steps of that row, train.updates_per_step, number of seeds) and a link to the record.
Only runs under the current task rules (docs/results.md, "Task rules") are listed.
Checks: every MANIFEST folder exists, every command of COMMANDS appears verbatim on its
domain's page (PAGES), and that page links to the record.
`--add DOMAIN ALGO FOLDER` (repeatable, FOLDER relative to the repository root) adds or
replaces one manifest entry without editing this file: e.g. the rest of the Bumps-1D list
at one update per env step in runs/b1d_ref/, once finished (better: copy them under
docs/data/ and add them to MANIFEST and COMMANDS below). Stdlib only.
"""
import argparse, csv, json, os, re, statistics

DATA = os.path.dirname(os.path.abspath(__file__))
DOCS, ROOT = os.path.dirname(DATA), os.path.dirname(os.path.dirname(DATA))
B1D_500 = "Bumps-1D, 500 episodes"  # the reference's budget on Bumps-1D, counted in episodes
DOMAINS = ["Car-Flag", "Bumps-1D", B1D_500, "Bumps-2D", "Minigrid-Memory", "Minigrid-Crossing",
           "LunarLander-P", "LunarLander-V", "Block-Picking"]
ALGOS = {"cosil": "COSIL", "bc": "BC", "dagger": "DAgger", "sac": "SAC", "bc2sac": "BC2SAC",
         "bc_sac": "BC+SAC", "advisor": "ADVISOR", "td3": "TD3",
         # the paper's other baselines: on-policy (at their own budgets) and model-based
         "ppo": "PPO", "adv_on": "ADV-On", "dpfrl": "DPFRL", "vrm": "VRM"}
PAGES = {"Car-Flag": "car_flag.md", "Bumps-1D": "bumps_1d.md", B1D_500: "bumps_1d.md", "Bumps-2D": "bumps_2d.md",
         "Minigrid-Memory": "minigrid_memory.md", "Minigrid-Crossing": "minigrid_crossing.md",
         "LunarLander-P": "lunarlander.md", "LunarLander-V": "lunarlander.md",
         "Block-Picking": "block_picking.md"}                 # under docs/results/
RETURN = {"LunarLander-P", "LunarLander-V"}                   # mean return; the rest success
DISCRETE = {"Bumps-1D", B1D_500, "Bumps-2D", "Minigrid-Memory", "Minigrid-Crossing"}  # SAC = SAC-discrete
CONTINUOUS_ONLY, DISCRETE_ONLY = {"td3", "vrm"}, {"adv_on"}  # the others' configs are refused there
ON_POLICY = {"ppo", "adv_on", "dpfrl"}  # their cells say "on-policy", not an update rate
# Rows read at an episode count, not at their last evaluation: each seed at its first
# evaluation with this many episodes collected (metrics.csv's `episodes`, the warm-up's
# included). Bumps-1D's 500 iterations of one episode are 525: the 500 random warm-up steps
# hold 11-37 episodes, 24 on average (docs/results/bumps_1d.md, "At the reference's 500 episodes").
READ_AT = {B1D_500: 525}

LLP_BASELINES = ("bc", "advisor", "bc_sac", "bc2sac", "sac")  # of the 2-seed 40.8k comparison on LunarLander-P
LLV_BASELINES = ("bc", "bc_sac", "advisor", "bc2sac", "sac")  # of the 2-seed 20.8k comparison on LunarLander-V
LLV_REST = ("dagger", "td3")                                    # the same comparison's second command
ON_POLICY_RUNS = ("ppo", "dpfrl", "adv_on")  # --algos of the 4-seed on-policy comparisons of 2026-12-24
B1D_500_RL = ("sac", "bc2sac", "bc_sac")  # rerun past their 500 episodes (1.5-3 times the 10.1k's env steps)
B1D_REF = ("cosil", "bc", "dagger", "sac", "bc2sac", "bc_sac", "advisor")  # Bumps-1D's comparison at 1 update per env step

# (domain, algorithm) -> record folder under docs/data/, or a tuple of folders holding
# other seeds of the same run. Where several current records exist, the one at the highest
# update rate / largest budget (Car-Flag: the reference's 1 update per env step for COSIL,
# BC, SAC; the 0.25 comparison for the rest).
MANIFEST = {
    **{("Car-Flag", a): f"car_flag_2026-12-24/{a}" for a in ("cosil", "bc")},
    ("Car-Flag", "sac"): "car_flag_2026-12-16/reference/sac",
    **{("Car-Flag", a): f"car_flag_2026-12-16/compare/{a}" for a in ("dagger", "bc2sac", "bc_sac", "advisor", "td3")},
    **{("Bumps-1D", a): f"bumps_1d_2026-12-24/{a}" for a in B1D_REF},
    (B1D_500, "cosil"): "bumps_1d_2026-12-25/eval_500/cosil",  # evaluations 500 env steps apart, read near the count
    **{(B1D_500, a): f"bumps_1d_2026-12-24/{a}" for a in ("bc", "dagger", "advisor")},
    **{(B1D_500, a): (f"bumps_1d_2026-12-25/{a}", f"bumps_1d_2026-12-25/seeds_2_3/{a}") for a in B1D_500_RL},
    ("Bumps-2D", "cosil"): "bumps_2d_2026-12-17/u1/cosil",
    **{("Bumps-2D", a): f"bumps_2d_2026-12-25/u1_pair/{a}" for a in ("bc", "sac")},  # COSIL's 1/step, seeds 0-1
    **{("Bumps-2D", a): f"bumps_2d_2026-12-24/{a}" for a in ON_POLICY_RUNS},
    **{("Minigrid-Memory", a): f"minigrid_memory_s7_2026-12-17/im2col/{a}" for a in ("cosil", "bc", "sac")},
    ("Minigrid-Crossing", "cosil"): "minigrid_crossing_2026-12-18/cross1_cosil",
    **{("Minigrid-Crossing", a): f"minigrid_crossing_2026-12-24/{a}" for a in ON_POLICY_RUNS},
    **{("Minigrid-Crossing", a): f"minigrid_crossing_2026-12-22/{a}"
       for a in ("bc", "dagger", "sac", "bc2sac", "bc_sac", "advisor")},
    ("LunarLander-P", "cosil"): "lunarlander_p_dbar-1_2026-12-16",
    ("LunarLander-V", "cosil"): "lunarlander_v_dbar-1_2026-12-21/llv_dbar-1",
    # PPO and DPFRL at PPO's budget; VRM with its own update rate (1 SAC update per env step)
    **{("Car-Flag", a): f"dpfrl_car_flag_2026-12-22/{a}" for a in ("ppo", "dpfrl")},
    **{("Bumps-1D", a): f"dpfrl_bumps_1d_2026-12-22/{a}" for a in ("ppo", "dpfrl")},
    **{("Minigrid-Memory", a): f"dpfrl_minigrid_memory_2026-12-22/{a}" for a in ("ppo", "dpfrl")},
    ("Minigrid-Memory", "adv_on"): "minigrid_memory_2026-12-24/adv_on",
    ("Bumps-1D", "adv_on"): "bumps_1d_2026-12-16/on_policy/adv_on",  # the appendix's table 2 settings
    ("Car-Flag", "vrm"): "vrm_car_flag_2026-12-22/vrm",
    ("LunarLander-P", "vrm"): "vrm_lunarlander_p_2026-12-22/vrm",
    **{("LunarLander-P", a): f"lunarlander_p_2026-12-23/{a}" for a in LLP_BASELINES},
    **{("LunarLander-V", a): f"lunarlander_v_2026-12-24/{a}" for a in LLV_BASELINES + LLV_REST + ("ppo", "dpfrl")},
    **{("LunarLander-P", a): f"lunarlander_p_2026-12-25/{a}" for a in ("ppo", "dpfrl")},
}
# Why a cell has no run (a cell without a run and without a reason here is an error).
# measured on Bumps-2D at 1/step, 2 seeds to 50.8k: SAC-discrete 80.5 min, BC 32.6 min (docs/results/bumps_2d.md)
HOURS_B2D = "not run yet (about 1.4 h per 2 seeds at 1/step)"  # the algorithms with a critic, as SAC-discrete
HOURS_MEM = "out of budget (1.5 h each, 4 s)"
HOURS_LLP = "out of budget (1 h each, 2 s)"
WHY = {
    **{("Bumps-2D", a): HOURS_B2D for a in ("bc2sac", "bc_sac", "advisor")},
    ("Bumps-2D", "dagger"): "not run yet (about 35 min per 2 seeds at 1/step, as BC)",
    **{("Minigrid-Memory", a): HOURS_MEM for a in ("dagger", "bc2sac", "bc_sac", "advisor")},
    **{("LunarLander-P", a): HOURS_LLP for a in ("dagger", "td3")},
    ("LunarLander-V", "vrm"): "out of budget (1 h at 10k, 4 s)",
    **{(B1D_500, a): "on-policy: row above" for a in ON_POLICY},
}
# Words added to a cell's note, where its record differs from the row's task.
NOTE = {("Minigrid-Memory", a): "S13" for a in ("ppo", "dpfrl", "adv_on")}

# The state expert's own score on each task (same metric as the row), and where it comes from.
EXPERT = {
    "Car-Flag": "0.50",           # exact: succeeds iff green is on the right, a fair coin (envs_mjx/car_flag.py);
                                  # measured 0.486 / 1000 and 0.491 / 4000 episodes (docs/results/car_flag.md, "The
                                  # expert"; tests/test_car_flag.py::test_expert_succeeds_in_half_the_episodes)
    "Bumps-1D": "0.825",          # exact over the reset distribution, 0.8248 (docs/results/bumps_1d.md, "The task")
    B1D_500: "0.825",
    "Bumps-2D": "0.077",          # exact, 13/168 (docs/results/bumps_2d.md, "The task"; 0.081 over 4000 episodes)
    "Minigrid-Memory": "1.00 on S13; S7 not measured",  # BFS expert 200/200 layouts, S13 only
                                  # (tests/test_minigrid.py::test_expert_succeeds_in_every_layout); records are S7
    "Minigrid-Crossing": "1.00",  # BFS expert 200/200 layouts, S9N1 (same test; docs/results/minigrid_crossing.md)
    "LunarLander-P": "120.4",     # packaged expert on the full state, within the 160-step limit, 50 episodes
    "LunarLander-V": "120.4",     # (docs/results/lunarlander.md, "What 160 steps allow"); its 122.3 is expert.json's 100
    "Block-Picking": "1.00",      # waypoint expert, 200 of 200 episodes (docs/results/block_picking.md, benchmarks/block_picking.py)
}

# Record folder -> the command(s) that made it, quoted from its domain's page under docs/results/
# (each checked below). Fragments in parentheses or starting with # are notes, quoted as they are.
C = {
    "mem": "cosil compare minigrid_memory --algos {a} --seeds 4 --no-progress --set env.kwargs.size=7 --set train.pack_buckets=2 --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every=2500 --set train.total_env_steps=20000 --out runs/mem7i_{a}",
    "cf_ref": "cosil compare car_flag --algos {a} --seeds 4 --no-progress --set train.total_env_steps=10000 --set train.eval_every=1000 --out runs/ref_{a}",
}
COMMANDS = {
    **{f"car_flag_2026-12-24/{a}": ["cosil compare car_flag --algos cosil,bc --seeds 2 --no-progress --set train.total_env_steps=40000 --set train.eval_every=1000 --out runs/car_flag_40k"]
       for a in ("cosil", "bc")},
    "car_flag_2026-12-16/reference/sac": [C["cf_ref"].format(a="sac")],
    **{f"car_flag_2026-12-16/compare/{a}": ["bash scripts/compare.sh car_flag 10000 runs/compare_car_flag_zone"]
       for a in ("dagger", "bc2sac", "bc_sac", "advisor", "td3")},
    **{f"bumps_1d_2026-12-24/{a}": ["cosil compare bumps_1d --seeds 4 --no-progress --out runs/b1d_ref"] for a in B1D_REF},
    "bumps_1d_2026-12-25/sac": ["cosil compare bumps_1d --algos sac --seeds 2 --no-progress --set train.total_env_steps=30000 --set train.eval_every=1000 --out runs/b1d_500ep_rl"],
    "bumps_1d_2026-12-25/bc_sac": ["cosil compare bumps_1d --algos bc_sac --seeds 2 --no-progress --set train.total_env_steps=15000 --set train.eval_every=1000 --out runs/b1d_500ep_rl"],
    "bumps_1d_2026-12-25/bc2sac": ["cosil compare bumps_1d --algos bc2sac --seeds 2 --no-progress --set train.total_env_steps=20000 --set train.eval_every=1000 --out runs/b1d_500ep_rl"],
    "bumps_1d_2026-12-25/eval_500/cosil": ["cosil compare bumps_1d --algos cosil --seeds 4 --no-progress --set train.total_env_steps=5500 --set train.eval_every=500 --out runs/b1d_500ep_e500"],
    **{f"bumps_1d_2026-12-25/seeds_2_3/{a}": [f"cosil compare bumps_1d --algos {a} --seeds 2 --no-progress --set seed=2 --set train.total_env_steps={n} --set train.eval_every=1000 --out runs/b1d_500ep_s23"]
       for a, n in (("sac", 20000), ("bc2sac", 20000), ("bc_sac", 15000))},
    "bumps_2d_2026-12-17/u1/cosil": ["cosil compare bumps_2d --algos cosil --seeds 4 --no-progress --set train.num_envs=4 --set train.updates_per_step=1.0 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=50000 --out runs/b2d_u1"],
    **{f"bumps_2d_2026-12-25/u1_pair/{a}": ["cosil compare bumps_2d --algos bc,sac --seeds 2 --no-progress --set train.num_envs=4 --set train.updates_per_step=1.0 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=50000 --out runs/b2d_u1_pair"]
       for a in ("bc", "sac")},
    **{f"bumps_2d_2026-12-24/{a}": ["cosil compare bumps_2d --algos ppo,dpfrl,adv_on --seeds 4 --no-progress --out runs/onpolicy_bumps_2d"]
       for a in ON_POLICY_RUNS},
    **{f"minigrid_memory_s7_2026-12-17/im2col/{a}": [C["mem"].format(a=a)] for a in ("cosil", "bc", "sac")},
    **{f"minigrid_crossing_2026-12-24/{a}": ["cosil compare minigrid_crossing --algos ppo,dpfrl,adv_on --seeds 4 --no-progress --out runs/onpolicy_minigrid_crossing"]
       for a in ON_POLICY_RUNS},
    "minigrid_crossing_2026-12-18/cross1_cosil": ["cosil train configs/minigrid_crossing/cosil.yaml --seeds 2 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=10000 --out runs/cross1_cosil"],
    **{f"minigrid_crossing_2026-12-22/{a}": ["cosil compare minigrid_crossing --algos bc,dagger,sac,bc2sac,bc_sac,advisor --seeds 2 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=10000 --out runs/cross_baselines"]
       for a in ("bc", "dagger", "sac", "bc2sac", "bc_sac", "advisor")},
    "lunarlander_p_dbar-1_2026-12-16": ["cosil train configs/lunarlander_p/cosil.yaml --seeds 4 --set train.total_env_steps=40000 --set train.eval_every=2000 --out runs/lunarlander_p_dbar-1", "cosil resume runs/lunarlander_p_dbar-1"],
    "lunarlander_v_dbar-1_2026-12-21/llv_dbar-1": ["cosil train configs/lunarlander_v/cosil.yaml --seeds 4 --no-progress --set train.total_env_steps=20000 --set train.eval_every=2000 --out runs/llv_dbar-1"],
    **{f"dpfrl_{d}_2026-12-22/{a}": [f"cosil compare {d} --algos ppo,dpfrl --seeds 4 --no-progress --out runs/dpfrl_{d}"]
       for d in ("car_flag", "bumps_1d") for a in ("ppo", "dpfrl")},
    **{f"dpfrl_minigrid_memory_2026-12-22/{a}": ["cosil compare minigrid_memory --algos ppo,dpfrl --seeds 4 --out runs/dpfrl_minigrid_memory"]
       for a in ("ppo", "dpfrl")},
    **{f"lunarlander_{d}_{day}/{a}": [f"cosil compare lunarlander_{d} --algos ppo,dpfrl --seeds 4 --no-progress --out runs/onpolicy_lunarlander_{d}"]
       for d, day in (("v", "2026-12-24"), ("p", "2026-12-25")) for a in ("ppo", "dpfrl")},
    "minigrid_memory_2026-12-24/adv_on": ["cosil compare minigrid_memory --algos adv_on --seeds 4 --no-progress --out runs/onpolicy_minigrid_memory"],
    "bumps_1d_2026-12-16/on_policy/adv_on": ["bash scripts/on_policy.sh bumps_1d 51200 3200 runs/onpolicy_bumps_1d"],
    **{f"vrm_lunarlander_p_2026-12-22/{a}": ["cosil compare lunarlander_p --algos sac,vrm --seeds 4 --set train.total_env_steps=10000 --set train.eval_every=2000 --out runs/vrm_lunarlander_p"]
       for a in ("sac", "vrm")},
    "vrm_car_flag_2026-12-22/vrm": ["cosil compare car_flag --algos vrm --seeds 4 --set train.eval_every=1000 --out runs/vrm_car_flag"],
    **{f"lunarlander_p_2026-12-23/{a}": ["cosil compare lunarlander_p --algos bc,advisor,bc_sac,bc2sac,sac --seeds 2 --no-progress --set train.eval_every=2000 --out runs/llp_40k"]
       for a in LLP_BASELINES},
    **{f"lunarlander_v_2026-12-24/{a}": ["cosil compare lunarlander_v --algos bc,bc_sac,advisor,bc2sac,sac --seeds 2 --no-progress --set train.total_env_steps=20000 --set train.eval_every=2000 --out runs/llv_20k"]
       for a in LLV_BASELINES},
    **{f"lunarlander_v_2026-12-24/{a}": ["cosil compare lunarlander_v --algos dagger,td3 --seeds 2 --no-progress --set train.total_env_steps=20000 --set train.eval_every=2000 --out runs/llv_20k"]
       for a in LLV_REST},
}


def page_text(domain: str) -> str:
    """The domain's results page, whitespace collapsed and backslash continuations joined."""
    path = os.path.join(DOCS, "results", PAGES[domain])
    if not os.path.exists(path):
        print(f"warning: {os.path.relpath(path, ROOT)} is missing")
        return ""
    return re.sub(r"\s+", " ", re.sub(r"\\\n\s*#?", " ", open(path).read()))


def train_setting(folder, key):
    """train.<key> from config.yaml (a flat two-level YAML; no yaml module needed)."""
    section = None
    for line in open(os.path.join(folder, "config.yaml")):
        if not line.startswith(" "):
            section = line.split(":")[0]
        elif section == "train" and line.strip().startswith(key + ":"):
            return float(line.split(":", 1)[1])


def seed_rows(folder):
    """(seed, its metrics.csv rows) of every seed of a record folder."""
    run = json.load(open(os.path.join(folder, "run.json")))
    return [(s, list(csv.DictReader(open(f"{folder}/seed_{s}/metrics.csv")))) for s in run["seeds"]]


def cell(folders, metric, note="", on_policy=False, at=None):
    """A cell from one record folder, or from several holding other seeds of one run (same
    config): each seed's last evaluation, or with `at` its first with `at` episodes."""
    finals, steps = [], set()
    for folder in folders:
        for s, rows in seed_rows(folder):
            if at is not None:
                reached = [r for r in rows if float(r["episodes"]) >= at]
                if not reached:
                    raise SystemExit(f"error: {folder} seed {s} never reaches {at} episodes")
                rows = reached[:1]
            finals.append(float(rows[-1][metric]))
            steps.add(float(rows[-1]["env_steps"]))
    ups, digits = train_setting(folders[0], "updates_per_step"), 1 if metric == "eval/return" else 2
    if at is None and min(steps) < train_setting(folders[0], "total_env_steps"):
        print(f"warning: {folders[0]} stops before its budget")
    k = (f"{min(steps) / 1000:.1f}-{max(steps) / 1000:.1f}k" if at is not None and len(steps) > 1
         else "/".join(f"{x / 1000:.1f}k" for x in sorted(steps)))  # one value unless the seeds disagree
    return (f"{statistics.mean(finals):.{digits}f} ± {statistics.pstdev(finals):.{digits}f}",
            f"({k}, {'on-policy' if on_policy else f'{ups:g}/step'}, {len(finals)} s{', ' + note if note else ''})")


def table(folders: dict, link_base: str, with_commands: bool = True) -> str:
    """The table (and the commands of its records), with links relative to link_base."""
    head = ["domain"] + [ALGOS[a] + (" (SAC-discrete on discrete)" if a == "sac" else "") for a in ALGOS] + ["expert"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    cmds = []
    for d in DOMAINS:
        metric = "eval/return" if d in RETURN else "eval/success"
        page = os.path.join(DOCS, "results", PAGES[d])
        row, by_cmd = [f"[{d}]({os.path.relpath(page, link_base)}) ({'return' if d in RETURN else 'success'})"], {}
        for a in ALGOS:
            fs = folders.get((d, a))
            if fs:
                value, note = cell(fs, metric, NOTE.get((d, a), ""), a in ON_POLICY, READ_AT.get(d))
                more = "".join(f" [+ seeds]({os.path.relpath(f, link_base)})" for f in fs[1:])
                row.append(f"[{value}]({os.path.relpath(fs[0], link_base)}){more} {note}")
                per_folder = [COMMANDS.get(os.path.relpath(f, DATA), []) for f in fs]
                frags = [q for qs in per_folder for q in qs]
                text = "command not recorded"
                if frags:  # a folder's commands in order ("then"); other seeds' folders after "and"
                    text = " and ".join(" ".join(("" if q[0] in "(#" or q is qs[0] else "then ") + (q if "`" in q else f"`{q}`")
                                                 for q in qs) for qs in per_folder if qs)
                    missing = [q for q in frags if q not in page_text(d)]
                    if missing:
                        text += f" (not found verbatim in docs/results/{PAGES[d]})"
                        print(f"not in docs/results/{PAGES[d]}:", missing)
                by_cmd.setdefault(text, []).append(ALGOS[a])
            elif a in CONTINUOUS_ONLY and d in DISCRETE:
                row.append("n/a (discrete actions)")
            elif a in DISCRETE_ONLY and d not in DISCRETE:
                row.append("n/a (continuous actions)")
            elif d == "Block-Picking":
                row.append("needs a GPU")
            elif (d, a) in WHY:
                row.append(WHY[(d, a)])
            else:
                raise SystemExit(f"error: {d} {a} has neither a record in MANIFEST nor a reason in WHY")
        lines.append("| " + " | ".join(row + [EXPERT[d]]) + " |")
        cmds.append(f"- **{d}**: " + ("; ".join(f"{', '.join(v)}: {k}" for k, v in by_cmd.items()) or "no records"))
    return ("Final evaluation, mean ± std over seeds (success rate; mean return on LunarLander), "
            "then (env steps, updates per env step or on-policy, seeds), each linked to its records; PPO, ADV-On and DPFRL "
            f"ran at their own (on-policy) budgets. The row \"{B1D_500}\" reads each seed at its first evaluation with "
            f"{READ_AT[B1D_500]} episodes instead (500 trained, about 25 in the random warm-up): the reference's budget "
            "there is 500 episodes, which take each algorithm its own env steps. A cell without a record says why: not applicable, needs a GPU, not run yet "
            "or out of budget (with the wall time it would take on this 2-core CPU). Made by "
            "`python3 docs/data/paper_table.py` from them.\n\n" + "\n".join(lines) +
            ("\n\nThe commands that made the records:\n\n" + "\n".join(cmds) if with_commands else "") + "\n")


def check_manifest(folders: dict) -> None:
    """Every record folder exists, and its domain's page links to it."""
    for (d, a), fs in folders.items():
        for f in fs:
            if not os.path.isdir(f):
                raise SystemExit(f"error: the record of {d} {a} is missing: {os.path.relpath(f, ROOT)}")
            page = os.path.join(DOCS, "results", PAGES[d])
            link = os.path.relpath(f, os.path.dirname(page))
            if os.path.exists(page) and link not in open(page).read():
                print(f"warning: docs/results/{PAGES[d]} does not link to {link}")


def replace_between_markers(path: str, text: str) -> None:
    """Puts text between the <!-- paper table --> markers of a markdown file."""
    start, end = "<!-- paper table: made by docs/data/paper_table.py -->\n", "<!-- end of the paper table -->"
    page = open(path).read() if os.path.exists(path) else ""
    if start in page and end in page:
        page = page[: page.index(start) + len(start)] + text + page[page.index(end):]
        open(path, "w").write(page)
    else:
        print(f"warning: no paper-table markers in {os.path.relpath(path, ROOT)}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--add", nargs=3, action="append", default=[], metavar=("DOMAIN", "ALGO", "FOLDER"))
    args = ap.parse_args()
    folders = {key: [os.path.join(DATA, f) for f in ((f,) if isinstance(f, str) else f)]
               for key, f in MANIFEST.items()}
    folders.update({(d, a): [os.path.join(ROOT, f)] for d, a, f in args.add})
    check_manifest(folders)
    text = table(folders, DOCS)
    open(os.path.join(DATA, "paper_table.md"), "w").write(table(folders, DATA))
    replace_between_markers(os.path.join(DOCS, "results.md"), text)
    replace_between_markers(os.path.join(ROOT, "README.md"), table(folders, ROOT, with_commands=False))
    print(text)
