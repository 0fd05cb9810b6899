"""Every speed figure in one run: env rates, the update, seed sweeps, the PyTorch peer, a run.

    python benchmarks/throughput.py            # everything, ending in one table (~30 min)
    python benchmarks/throughput.py --quick    # all but the fixed 10k-step run
    python benchmarks/throughput.py --envs minigrid_memory,minigrid_crossing   # those envs only
    python benchmarks/throughput.py --sweep    # the update of 1, 2, 4, 8 vmapped seeds

Reference points (docs/performance.md, the authors' PyTorch trainer on this kind of 2-core CPU):
one COSIL update at B=32, T=161 takes 178 ms on two threads; about 10 GFLOP per update
at ~190 GFLOP/s puts the arithmetic floor near 55 ms.
"""
import argparse
import os
import re
import subprocess
import time

import jax
import jax.numpy as jnp

import cosil_jax as cj
from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.core.batch import Batch
from cosil_jax.nets.networks import make_networks
from cosil_jax.training.learner import make_learner

FLOOR_UPDATE_MS = 55.0


def timed(fn, *args, repeats):
    """Median wall time of fn(*args) in seconds, after one compiling call."""
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def env_throughput(name: str, num_envs: int, steps: int, resets: bool = False) -> float:
    """Env steps/s of `steps` vmapped env.step calls with uniformly random actions; with
    `resets`, finished episodes restart as in training (a fresh reset selected where done)."""
    env = cj.make_env(name)

    def random_action(key):
        if env.discrete:
            return jax.random.randint(key, (num_envs,), 0, env.action_size)
        return jax.random.uniform(key, (num_envs, env.action_size), minval=-1, maxval=1)

    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, num_envs))

        def step(s, k):
            k_act, k_reset = jax.random.split(k)
            s = jax.vmap(env.step)(s, random_action(k_act))
            if not resets:
                return s, None
            fresh = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
            return jax.tree.map(lambda a, b: jnp.where(s.done.reshape((-1,) + (1,) * (a.ndim - 1)) > 0, a, b), fresh, s), None

        return jax.lax.scan(step, state, jax.random.split(key, steps))[0].obs

    seconds = timed(jax.jit(run), jax.random.PRNGKey(0), repeats=3)
    return num_envs * steps / seconds


def timed_interleaved(fns: dict, repeats: int) -> dict:
    """{name: (min, median)} seconds of each zero-argument fn, calls alternated so that a
    slow spell of this shared host affects every variant alike."""
    for fn in fns.values():
        jax.block_until_ready(fn())
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            jax.block_until_ready(fn())
            times[name].append(time.perf_counter() - start)
    return {name: (min(t), sorted(t)[len(t) // 2]) for name, t in times.items()}


def make_update(length: int, buckets: int, matmul_dtype: str = "float32", batch_size: int = 32, seeds: int = 0,
                rnn: str = "gru"):
    """A zero-argument jitted COSIL update on a batch whose episodes all have `length` steps;
    with `seeds` > 0, the update of that many seeds vmapped, as a sweep runs it (each seed
    its own parameters and batch)."""
    update, args = update_and_args(length, buckets, matmul_dtype, batch_size, seeds, rnn)
    return lambda: update(*args)


def update_and_args(length: int, buckets: int, matmul_dtype: str = "float32", batch_size: int = 32, seeds: int = 0,
                    rnn: str = "gru"):
    """make_update's jitted function and its arguments, apart (for lowering and profiling)."""
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {
        "train.length_buckets": buckets, "network.matmul_dtype": matmul_dtype, "network.rnn": rnn})
    networks = make_networks(cfg.network, 3, 1)
    learner = make_learner(networks, cfg, get_algorithm(cfg.algo.name), 160)
    key = jax.random.PRNGKey(0)
    rows = 161
    batch = Batch(
        obs=jax.random.normal(key, (batch_size, rows, 3)), state=jnp.zeros((batch_size, rows, 3)),
        action=jnp.tanh(jax.random.normal(key, (batch_size, rows, 1))), reward=jnp.zeros((batch_size, rows)),
        terminal=jnp.zeros((batch_size, rows)), expert_action=jnp.ones((batch_size, rows, 1)),
        length=jnp.full((batch_size,), length, jnp.int32),
    )
    if not seeds:
        return jax.jit(learner.update), (learner.init(key), batch, key, jnp.float32(0.5))
    keys = jax.random.split(key, seeds)
    states = jax.vmap(learner.init)(keys)
    batches = jax.tree.map(lambda x: jnp.stack([jnp.roll(x, i, axis=0) for i in range(seeds)]), batch)
    return jax.jit(jax.vmap(learner.update, in_axes=(0, 0, 0, None))), (states, batches, keys, jnp.float32(0.5))


def fixed_run(env_steps: int):
    """A COSIL run of `env_steps` training steps at one update per env step (reference config)."""
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {
        "train.total_env_steps": env_steps, "train.eval_every": env_steps // 5})
    train = jax.jit(cj.make_train(cfg))
    start = time.perf_counter()
    compiled = train.lower(jax.random.PRNGKey(0)).compile()
    compile_seconds = time.perf_counter() - start
    start = time.perf_counter()
    out = jax.block_until_ready(compiled(jax.random.PRNGKey(0)))
    return compile_seconds, time.perf_counter() - start, jax.device_get(out.metrics)


ENVS = ("car_flag", "bumps_1d", "bumps_2d", "minigrid_memory", "minigrid_crossing")
DEFAULT_PEER_PYTHON = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "peer-venv", "bin", "python")


def env_rates(names, table):
    for name in names:
        print(f"\n{name}, 100 steps of vmapped env.step with resets (random actions):")
        rates = {n: env_throughput(name, n, 100, resets=True) for n in (1, 64, 256)}
        for n, rate in rates.items():
            print(f"  {n:4d} envs: {rate:12,.0f} env steps/s")
        table.append((f"{name} env steps/s at 1 / 64 / 256 envs",
                      " / ".join(f"{r:,.0f}" for r in rates.values()), f"{rates[256] / rates[1]:.0f}x from 1 to 256 envs"))


def update_times(table):
    print("\nOne jitted COSIL update, B=32 episodes, GRU(128), reference networks "
          "(min / median of 20 alternated calls):")
    full = timed_interleaved({dtype: make_update(160, 1, dtype) for dtype in ("float32", "bfloat16")}, 20)
    for dtype, (best, median) in full.items():
        print(f"  T=161, {dtype:8s} matmuls: {best * 1e3:6.1f} / {median * 1e3:6.1f} ms "
              f"= {median / (32 * 161) * 1e6:5.2f} us per sequence step, {median * 1e3 / FLOOR_UPDATE_MS:.2f}x "
              f"the floor of ~{FLOOR_UPDATE_MS:.0f} ms")
    f32, bf16 = full["float32"][1], full["bfloat16"][1]
    table.append(("COSIL update, T=161, float32 / bfloat16 operands", f"{f32 * 1e3:.0f} / {bf16 * 1e3:.0f} ms",
                  f"bfloat16 takes {bf16 / f32:.2f}x the float32 time"))
    short = timed_interleaved({length: make_update(length, 4) for length in (40, 80)}, 10)
    for length, (best, median) in short.items():
        print(f"  longest episode {length:3d} steps, 4 length buckets, float32: {median * 1e3:7.1f} ms "
              f"({f32 / median:.2f}x less than padding to 161)")
        table.append((f"COSIL update, longest episode {length}, 4 length buckets", f"{median * 1e3:.0f} ms",
                      f"{f32 / median:.2f}x less than T=161"))


def sweep_scaling(table):
    print("\nOne jitted COSIL update of S vmapped seeds, B=32, T=161, GRU(128), float32 "
          "(min / median of 10 alternated calls):")
    sweep = timed_interleaved({s: make_update(160, 1, seeds=s) for s in (1, 2, 4, 8)}, 10)
    one = sweep[1][1]
    for s, (best, median) in sweep.items():
        print(f"  S={s}: {best * 1e3:7.1f} / {median * 1e3:7.1f} ms = {median / s * 1e3:6.1f} ms per seed-update, "
              f"{median / one:.2f}x one seed")
        table.append((f"update of S={s} vmapped seeds", f"{median * 1e3:.0f} ms = {median / s * 1e3:.0f} ms per seed",
                      f"{median / one:.2f}x one seed"))


def peer(python: str, table):
    """benchmarks/peer_update.py in its own venv (torch is not our dependency): the update
    at 1 and 2 cores, then the 4-seed sweep, each against ours in the same processes."""
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peer_update.py")
    for extra in ([], ["--sweep", "--rnn", "gru"], ["--sweep", "--rnn", "lstm"]):
        print(f"\n{' '.join(['peer_update.py', *extra])} (in {python}):", flush=True)
        result = subprocess.run([python, script, *extra], capture_output=True, text=True)
        print(result.stdout, end="")
        if result.returncode:
            print(result.stderr[-2000:])
            continue
        label = ""
        for line in result.stdout.splitlines():
            cores = re.search(r"(\d+) core\(s\)", line)
            label = f"{cores[1]} core(s)" if cores else label
            one = re.search(r"(\w+): peer .* / +([\d.]+) ms, ours .* / +([\d.]+) ms, peer / ours ([\d.]+)x", line)
            if one:
                table.append((f"update against the PyTorch peer, {one[1].upper()}, {label}",
                              f"peer {one[2]} ms, ours {one[3]} ms (medians)", f"{one[4]}x (peer / ours)"))
            swept = re.search(r"median of the rounds: peer ([\d.]+) ms, ours \((.*)\) ([\d.]+) ms.* ([\d.]+)x", line)
            if swept:
                table.append((f"4-seed sweep on 2 cores against the peer (2 x 1-thread processes), {extra[-1].upper()}, "
                              f"ours as {swept[2]}, per seed-update", f"peer {swept[1]} ms, ours {swept[3]} ms",
                              f"{swept[4]}x (peer / ours)"))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="skip the fixed 10k-step run")
    parser.add_argument("--run-steps", type=int, default=10_000)
    parser.add_argument("--envs", help="comma-separated env names: time only these, at 1, 64 and 256 envs")
    parser.add_argument("--sweep", action="store_true",
                        help="only the update of S = 1, 2, 4, 8 vmapped seeds, alternated")
    parser.add_argument("--peer-python", default=DEFAULT_PEER_PYTHON,
                        help="the peer venv's python (torch and this package); skipped if it does not exist "
                             "(default ../peer-venv/bin/python)")
    args = parser.parse_args()
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, jax {jax.__version__} on "
          f"{jax.devices()[0].platform}, {os.cpu_count()} CPUs, {len(os.sched_getaffinity(0))} usable")
    table = []
    if args.sweep:
        sweep_scaling(table)
        return
    if args.envs:
        env_rates(args.envs.split(","), table)
        return
    env_rates(ENVS, table)
    update_times(table)
    sweep_scaling(table)
    if os.path.exists(args.peer_python):
        peer(args.peer_python, table)
    else:
        print(f"\n(no peer: {args.peer_python} does not exist; see benchmarks/peer_update.py)")
    if not args.quick:
        compile_s, run_s, metrics = fixed_run(args.run_steps)
        updates = args.run_steps
        print(f"\nCOSIL on Car-Flag, {args.run_steps} env steps after warm-up, one update per env step "
              f"({updates} updates):")
        print(f"  compile {compile_s:.0f} s, run {run_s:.0f} s ({run_s / updates * 1e3:.1f} ms per env step "
              f"incl. its update)")
        print(f"  eval success over the run: {[round(float(x), 2) for x in metrics['eval/success']]}")
        table.append((f"COSIL run on Car-Flag, {updates} env steps and updates", f"compile {compile_s:.0f} s, run "
                      f"{run_s:.0f} s", f"{run_s / updates * 1e3:.1f} ms per env step"))
    print("\n| what | measured | ratio |\n| --- | --- | --- |")
    for row in table:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
