"""Wall time of a Dbar grid as one program (`cosil sweep`) against the same grid run one
configuration at a time (`cosil train` per value), measured in one script: the sweep
first, then the separate runs, each a fresh process, as a user would run them.

    python benchmarks/sweep_vs_separate.py [--config configs/car_flag/cosil.yaml] [--values 0,0.5,1.0]
        [--seeds 2] [--steps 1600] [--out runs/sweep_vs_separate]

Both sides train the same runs (the config, Car-Flag's COSIL by default, at the comparison
settings: 4 envs, 0.25 updates per env step) and record the same metrics; compile time is included, since a
user pays it. Timings only mean something on a quiet machine.
"""
import argparse
import subprocess
import sys
import time
from pathlib import Path


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/car_flag/cosil.yaml")
    parser.add_argument("--values", default="0,0.5,1.0", help="Dbar values")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=1600, help="env steps after the warm-up")
    parser.add_argument("--out", default="runs/sweep_vs_separate")
    args = parser.parse_args()
    out = Path(args.out)
    common = [args.config, "--seeds", str(args.seeds), "--no-progress",
              "--set", "train.num_envs=4", "--set", "train.updates_per_step=0.25",
              "--set", f"train.total_env_steps={args.steps}", "--set", f"train.eval_every={args.steps // 2}"]
    cosil = [sys.executable, "-m", "cosil_jax.cli"]

    def timed(command):
        start = time.time()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        return time.time() - start

    print(time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), flush=True)
    sweep = timed([*cosil, "sweep", *common, "--grid", f"algo.Dbar={args.values}", "--out", str(out / "sweep")])
    separate = [timed([*cosil, "train", *common, "--set", f"algo.Dbar={value}", "--out", str(out / f"Dbar={value}")])
                for value in args.values.split(",")]
    n = len(separate)
    print(f"{args.config}: {n} Dbar values x {args.seeds} seeds, {args.steps} env steps each:")
    print(f"  one program (cosil sweep): {sweep:.0f} s")
    print(f"  one config at a time (cosil train x {n}): {sum(separate):.0f} s ({', '.join(f'{t:.0f}' for t in separate)})")
    print(f"  ratio: {sum(separate) / sweep:.2f}x")


if __name__ == "__main__":
    main()
