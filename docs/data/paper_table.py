#!/usr/bin/env python3
"""The paper's main comparison as one table, computed from the records under docs/data/.

    python3 docs/data/paper_table.py            # writes docs/data/paper_table.md
    python3 docs/data/paper_table.py --add Bumps-1D cosil runs/b1d_ref/cosil

Each cell: the last row of every seed's metrics.csv (eval/success, or eval/return on
LunarLander), mean ± std over the seeds (population std, as most of RESULTS.md's tables), then
(env steps of that row, train.updates_per_step, number of seeds) and a link to the record.
Only runs under the current task rules (docs/RESULTS.md, "Read this first") are listed.
`--add DOMAIN ALGO FOLDER` (repeatable, FOLDER relative to the repository root) adds or
replaces one manifest entry without editing this file: e.g. the Bumps-1D runs at one
update per env step in runs/b1d_ref/{cosil,bc,dagger}, once finished (better: copy them
under docs/data/ and add them to MANIFEST and COMMANDS below). Stdlib only.
"""
import argparse, csv, json, os, re, statistics

DATA = os.path.dirname(os.path.abspath(__file__))
DOCS, ROOT = os.path.dirname(DATA), os.path.dirname(os.path.dirname(DATA))
DOMAINS = ["Car-Flag", "Bumps-1D", "Bumps-2D", "Minigrid-Memory", "Minigrid-Crossing",
           "LunarLander-P", "LunarLander-V", "Block-Picking"]
ALGOS = {"cosil": "COSIL", "bc": "BC", "dagger": "DAgger", "sac": "SAC", "bc2sac": "BC2SAC",
         "bc_sac": "BC+SAC", "advisor": "ADVISOR", "td3": "TD3"}
RETURN = {"LunarLander-P", "LunarLander-V"}                   # mean return; the rest success
DISCRETE = {"Bumps-1D", "Bumps-2D", "Minigrid-Memory", "Minigrid-Crossing"}  # SAC = SAC-discrete

# (domain, algorithm) -> record folder under docs/data/. Where several current records
# exist, the one at the highest update rate / largest budget (Car-Flag: the reference's 1
# update per env step for COSIL, BC, SAC; the 0.25 comparison for the rest).
MANIFEST = {
    ("Car-Flag", "cosil"): "car_flag_2026-12-16/reference/cosil",
    ("Car-Flag", "bc"): "car_flag_2026-12-16/reference/bc",
    ("Car-Flag", "sac"): "car_flag_2026-12-16/reference/sac",
    **{("Car-Flag", a): f"car_flag_2026-12-16/compare/{a}" for a in ("dagger", "bc2sac", "bc_sac", "advisor", "td3")},
    **{("Bumps-1D", a): f"bumps_1d_2026-12-16/compare/{a}" for a in ("cosil", "bc", "sac")},
    ("Bumps-2D", "cosil"): "bumps_2d_2026-12-17/u1/cosil",
    ("Bumps-2D", "bc"): "bumps_2d_2026-12-17/bc",
    ("Bumps-2D", "sac"): "bumps_2d_2026-12-17/sac",
    **{("Minigrid-Memory", a): f"minigrid_memory_s7_2026-12-17/im2col/{a}" for a in ("cosil", "bc", "sac")},
    ("Minigrid-Crossing", "cosil"): "minigrid_crossing_2026-12-18/cross1_cosil",
    ("LunarLander-P", "cosil"): "lunarlander_p_dbar-1_2026-12-16",
    ("LunarLander-V", "cosil"): "lunarlander_v_dbar-1_2026-12-21/llv_dbar-1",
    ("LunarLander-V", "sac"): "lunarlander_v_80k_sac",       # per-seed files as metrics_seed_<s>.csv
}
# Cells with no record that are not simply "no run yet".
WHY = {("LunarLander-P", "sac"): "ran (80.8k), record lost"}  # RESULTS: "per-evaluation curves ... were lost"

# The state expert's own score on each task (same metric as the row), and where it comes from.
EXPERT = {
    "Car-Flag": "0.50",           # exact: succeeds iff green is on the right, a fair coin (envs_mjx/car_flag.py);
                                  # measured 0.486 / 1000 and 0.491 / 4000 episodes (RESULTS "The expert under the
                                  # zone rule"; tests/test_car_flag.py::test_expert_succeeds_in_half_the_episodes)
    "Bumps-1D": "0.825",          # exact over the reset distribution, 0.8248 (RESULTS "Bumps-1D")
    "Bumps-2D": "0.077",          # exact, 13/168 (RESULTS "Bumps-2D"; 0.081 over 4000 episodes)
    "Minigrid-Memory": "1.00 on S13; S7 not measured",  # BFS expert 200/200 layouts, S13 only
                                  # (tests/test_minigrid.py::test_expert_succeeds_in_every_layout); records are S7
    "Minigrid-Crossing": "1.00",  # BFS expert 200/200 layouts, S9N1 (same test; RESULTS "Conformance")
    "LunarLander-P": "120.4",     # packaged expert on the full state, within the 160-step limit, 50 episodes
    "LunarLander-V": "120.4",     # (RESULTS "What 160 steps allow"); its 122.3 is expert.json's 100 episodes
    "Block-Picking": "1.00",      # waypoint expert, 200 of 200 episodes (RESULTS "Block-Picking", benchmarks/block_picking.py)
}

# Record folder -> the command(s) that made it, quoted from RESULTS.md (each checked below).
C = {
    "cf_ref": "cosil compare car_flag --algos cosil,bc,sac --seeds 4 --no-progress --set train.total_env_steps=10000 --set train.eval_every=1000 --out runs/car_flag_reference",
    "b1d": "cosil compare bumps_1d --algos cosil,bc,sac --seeds 4 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every=2400 --set train.total_env_steps=9600 --out runs/compare_bumps_1d_rule16",
    "b2d": "cosil compare bumps_2d --algos cosil,bc,sac --seeds 4 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every=5000 --set train.total_env_steps=50000 --out runs/compare_bumps_2d",
    "mem": "cosil compare minigrid_memory --algos cosil --seeds 4 --no-progress --set env.kwargs.size=7 --set train.pack_buckets=2 --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.eval_every=2500 --set train.total_env_steps=20000 --out runs/mem7i_cosil",
}
MEM_NOTE = "# the same with --algos bc --out runs/mem7i_bc, and --algos sac --out runs/mem7i_sac"
COMMANDS = {
    "car_flag_2026-12-16/reference/cosil": ["bash benchmarks/car_flag_reference.sh 10000 runs/car_flag_reference"],
    "car_flag_2026-12-16/reference/bc": [C["cf_ref"], "(`--algos bc` and `--algos sac`, out directories `runs/ref_bc` and `runs/ref_sac`, otherwise the command above)"],
    **{f"car_flag_2026-12-16/compare/{a}": ["bash benchmarks/compare.sh car_flag 10000 runs/compare_car_flag_zone"]
       for a in ("dagger", "bc2sac", "bc_sac", "advisor", "td3")},
    **{f"bumps_1d_2026-12-16/compare/{a}": [C["b1d"]] for a in ("cosil", "bc", "sac")},
    "bumps_2d_2026-12-17/u1/cosil": ["cosil compare bumps_2d --algos cosil --seeds 4 --no-progress --set train.num_envs=4 --set train.updates_per_step=1.0 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=50000 --out runs/b2d_u1"],
    "bumps_2d_2026-12-17/bc": [C["b2d"], "# BC beside it on the other core: the same with --algos bc --out runs/compare_bumps_2d_bc"],
    "bumps_2d_2026-12-17/sac": ["cosil compare bumps_2d --algos sac --seeds 4 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=50000 --out runs/b2d_sac"],
    "minigrid_memory_s7_2026-12-17/im2col/cosil": [C["mem"]],
    "minigrid_memory_s7_2026-12-17/im2col/bc": [C["mem"], MEM_NOTE],
    "minigrid_memory_s7_2026-12-17/im2col/sac": [C["mem"], MEM_NOTE],
    "minigrid_crossing_2026-12-18/cross1_cosil": ["cosil train configs/minigrid_crossing/cosil.yaml --seeds 2 --no-progress --set train.num_envs=4 --set train.updates_per_step=0.25 --set train.pack_buckets=2 --set train.eval_every=2500 --set train.total_env_steps=10000 --out runs/cross1_cosil"],
    "lunarlander_p_dbar-1_2026-12-16": ["cosil train configs/lunarlander_p/cosil.yaml --seeds 4 --set train.total_env_steps=40000 --set train.eval_every=2000 --out runs/lunarlander_p_dbar-1", "cosil resume runs/lunarlander_p_dbar-1"],
    "lunarlander_v_dbar-1_2026-12-21/llv_dbar-1": ["cosil train configs/lunarlander_v/cosil.yaml --seeds 4 --no-progress --set train.total_env_steps=20000 --set train.eval_every=2000 --out runs/llv_dbar-1"],
    "lunarlander_v_80k_sac": ["cosil compare lunarlander_v --algos sac --seeds 4 --no-progress --set train.total_env_steps=80000 --set train.eval_every=2000 --out runs/lunarlander_80k/lunarlander_v"],
}
COMMANDS["car_flag_2026-12-16/reference/sac"] = COMMANDS["car_flag_2026-12-16/reference/bc"]


def train_setting(folder, key):
    """train.<key> from config.yaml (a flat two-level YAML; no yaml module needed)."""
    section = None
    for line in open(os.path.join(folder, "config.yaml")):
        if not line.startswith(" "):
            section = line.split(":")[0]
        elif section == "train" and line.strip().startswith(key + ":"):
            return float(line.split(":", 1)[1])


def cell(folder, metric):
    run = json.load(open(os.path.join(folder, "run.json")))
    finals, steps = [], set()
    for s in run["seeds"]:
        path = next(p for p in (f"{folder}/seed_{s}/metrics.csv", f"{folder}/metrics_seed_{s}.csv") if os.path.exists(p))
        last = list(csv.DictReader(open(path)))[-1]
        finals.append(float(last[metric]))
        steps.add(float(last["env_steps"]))
    ups, digits = train_setting(folder, "updates_per_step"), 1 if metric == "eval/return" else 2
    if min(steps) < train_setting(folder, "total_env_steps"):
        print(f"warning: {folder} stops before its budget")
    k = "/".join(f"{x / 1000:.1f}k" for x in sorted(steps))  # one value unless the seeds disagree
    return (f"{statistics.mean(finals):.{digits}f} ± {statistics.pstdev(finals):.{digits}f}",
            f"({k}, {ups:g}/step, {len(finals)} s)")


def table(folders: dict, link_base: str, results: str, with_commands: bool = True) -> str:
    """The table (and the commands of its records), with links relative to link_base."""
    head = ["domain"] + [ALGOS[a] + (" (SAC-discrete on discrete)" if a == "sac" else "") for a in ALGOS] + ["expert"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    cmds = []
    for d in DOMAINS:
        metric = "eval/return" if d in RETURN else "eval/success"
        row, by_cmd = [f"{d} ({'return' if d in RETURN else 'success'})"], {}
        for a in ALGOS:
            f = folders.get((d, a))
            if f:
                value, note = cell(f, metric)
                row.append(f"[{value}]({os.path.relpath(f, link_base)}) {note}")
                frags = COMMANDS.get(os.path.relpath(f, DATA))
                text = "command not recorded"
                if frags:
                    text = " ".join(("" if q[0] in "(#" or q is frags[0] else "then ") + (q if "`" in q else f"`{q}`")
                                    for q in frags)
                    missing = [q for q in frags if q not in results]
                    if missing:
                        text += " (not found verbatim in RESULTS.md)"
                        print("not in RESULTS.md:", missing)
                by_cmd.setdefault(text, []).append(ALGOS[a])
            elif a == "td3" and d in DISCRETE:
                row.append("n/a (discrete actions)")
            elif d == "Block-Picking":
                row.append("needs a GPU")
            else:
                row.append(WHY.get((d, a), "no run yet"))
        lines.append("| " + " | ".join(row + [EXPERT[d]]) + " |")
        cmds.append(f"- **{d}**: " + ("; ".join(f"{', '.join(v)}: {k}" for k, v in by_cmd.items()) or "no records"))
    return ("Final evaluation, mean ± std over seeds (success rate; mean return on LunarLander), "
            "then (env steps, updates per env step, seeds), each linked to its records; made by "
            "`python3 docs/data/paper_table.py` from them.\n\n" + "\n".join(lines) +
            ("\n\nThe commands that made the records:\n\n" + "\n".join(cmds) if with_commands else "") + "\n")


def replace_between_markers(path: str, text: str) -> None:
    """Puts text between the <!-- paper table --> markers of a markdown file."""
    start, end = "<!-- paper table: made by docs/data/paper_table.py -->\n", "<!-- end of the paper table -->"
    page = open(path).read()
    if start in page and end in page:
        page = page[: page.index(start) + len(start)] + text + page[page.index(end):]
        open(path, "w").write(page)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--add", nargs=3, action="append", default=[], metavar=("DOMAIN", "ALGO", "FOLDER"))
    args = ap.parse_args()
    folders = {key: os.path.join(DATA, f) for key, f in MANIFEST.items()}
    folders.update({(d, a): os.path.join(ROOT, f) for d, a, f in args.add})
    results = re.sub(r"\s+", " ", re.sub(r"\\\n\s*#?", " ", open(os.path.join(DOCS, "RESULTS.md")).read()))
    text = table(folders, DOCS, results)
    open(os.path.join(DATA, "paper_table.md"), "w").write(text)
    replace_between_markers(os.path.join(DOCS, "RESULTS.md"), text)
    replace_between_markers(os.path.join(ROOT, "README.md"), table(folders, ROOT, results, with_commands=False))
    print(text)
