"""On one GPU, in under 10 minutes: the COSIL update at S = 1, 4, 16, 64 vmapped seeds,
then a Car-Flag COSIL run of 4 seeds to 20k env steps, with their wall times.

    python benchmarks/gpu_sweep.py [--out runs/gpu_sweep]        # on the GPU machine
    python benchmarks/gpu_sweep.py --tiny                          # the same code, CPU-sized

The update is Car-Flag's reference one (B = 32 episodes of 161 rows, GRU(128), heads
[128, 128]), timed as in benchmarks/throughput.py: one compiling call, then the median of
10, sizes alternated. The run is `make_train` of configs/car_flag/cosil.yaml (1 env, 1
update per env step, its 5 warm-up episodes), 4 seeds vmapped in one program and one
process, as `cosil train --seeds 4` lays it out on a GPU; compile and run timed apart.
Prints a table and writes gpu_sweep.json. --tiny shrinks everything (S = 1, 2; GRU 16;
B = 4; 40 env steps) so that a CPU checks the script in a few minutes.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import timed_interleaved, update_and_args  # noqa: E402  (the update's timing, shared)

import cosil_jax as cj  # noqa: E402

TINY = {"network.rnn_size": 16, "network.head_sizes": [16, 16], "network.obs_embed": 8,
        "network.action_embed": 4, "train.batch_size": 4, "train.random_init_episodes": 1,
        "train.num_eval_episodes": 2}


def update_ms(seeds: list, tiny: bool) -> dict:
    batch = 4 if tiny else 32
    fns = {}
    for s in seeds:
        update, args = update_and_args(161, 4, batch_size=batch, seeds=s)
        fns[s] = (lambda update=update, args=args: update(*args))
    return {s: 1000 * median for s, (_, median) in timed_interleaved(fns, 10).items()}


def run_seconds(env_steps: int, seeds: int, tiny: bool) -> dict:
    overrides = {"train.total_env_steps": env_steps, "train.eval_every": env_steps // 4, **(TINY if tiny else {})}
    cfg = cj.load_config("configs/car_flag/cosil.yaml", overrides)
    keys = jnp.stack([jax.random.PRNGKey(s) for s in range(seeds)])
    train = jax.jit(jax.vmap(cj.make_train(cfg)))
    start = time.perf_counter()
    compiled = train.lower(keys).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    out = jax.device_get(jax.block_until_ready(compiled(keys)))
    run_s = time.perf_counter() - start
    success = out.metrics["eval/success"]  # [seeds, evaluations]
    return {"env_steps": env_steps, "seeds": seeds, "compile_s": compile_s, "run_s": run_s,
            "env_steps_per_s_all_seeds": seeds * env_steps / run_s,
            "final_success_per_seed": [float(x) for x in success[:, -1]]}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tiny", action="store_true", help="CPU-sized, to check the script")
    parser.add_argument("--out", default="runs/gpu_sweep")
    args = parser.parse_args()
    seeds = [1, 2] if args.tiny else [1, 4, 16, 64]
    env_steps = 40 if args.tiny else 20_000
    device = jax.devices()[0]
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}; {device.platform}: {device.device_kind}", flush=True)
    updates = update_ms(seeds, args.tiny)
    for s, ms in updates.items():
        print(f"update, {s:3d} seeds: {ms:8.1f} ms ({ms / s:7.1f} ms per seed-update)", flush=True)
    run = run_seconds(env_steps, 4, args.tiny)
    print(f"Car-Flag COSIL, 4 seeds to {env_steps} env steps: compile {run['compile_s']:.0f} s, "
          f"run {run['run_s']:.0f} s, {run['env_steps_per_s_all_seeds']:.1f} env steps/s (all seeds), "
          f"final success per seed {run['final_success_per_seed']}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "gpu_sweep.json").write_text(json.dumps(
        {"device": f"{device.platform}: {device.device_kind}", "tiny": args.tiny,
         "update_ms": {str(s): ms for s, ms in updates.items()}, "run": run}, indent=2))


if __name__ == "__main__":
    main()
