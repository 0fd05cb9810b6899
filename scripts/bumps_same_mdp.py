"""Do two versions of the Bumps physics give the same MDP? Same seeded random actions
(with resets) on 256 envs x 100 steps, in this checkout and at a git revision; prints
whether observations, rewards and done flags agree exactly.

    python scripts/bumps_same_mdp.py 841e7a7   # the 200-substep physics, before 2026-12-17

The old revision runs in a subprocess from `git archive` of it, with the editable
install's import hook removed so that its own cosil_jax and envs_mjx are imported.
"""
import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROLLOUT = r'''
import sys
src, name, out = sys.argv[1:4]
if src != "-":
    sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
    sys.path.insert(0, src)
import jax, numpy as np
import cosil_jax as cj
from cosil_jax.training.rollout import reset_where
env, n, steps = cj.make_env(name), 256, 100

def run(key):
    def step(s, k):
        k_act, k_reset = jax.random.split(k)
        s = jax.vmap(env.step)(s, jax.random.randint(k_act, (n,), 0, env.action_size))
        return reset_where(env, s.done > 0, s, k_reset), (s.obs, s.reward, s.done)
    first = jax.vmap(env.reset)(jax.random.split(key, n))
    return jax.lax.scan(step, first, jax.random.split(key, steps))[1]

obs, reward, done = jax.jit(run)(jax.random.PRNGKey(7))
np.savez(out, obs=obs, reward=reward, done=done)
'''


def rollout(src: str, name: str, out: Path) -> dict:
    subprocess.run([sys.executable, "-c", ROLLOUT, src, name, str(out)], check=True, stderr=subprocess.DEVNULL)
    return dict(np.load(out))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("rev", help="the git revision to compare this checkout with")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        old.mkdir()
        archive = subprocess.run(["git", "archive", args.rev], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        for name in ("bumps_1d", "bumps_2d"):
            a = rollout(str(old), name, Path(tmp) / f"{name}_old.npz")
            b = rollout("-", name, Path(tmp) / f"{name}_new.npz")
            for key in a:
                same = np.array_equal(a[key], b[key])
                print(f"{name} {key}: {'identical' if same else f'{np.sum(a[key] != b[key])} of {a[key].size} differ'}")
            print(f"{name}: {int(a['done'].sum())} episodes ended, reward sum {a['reward'].sum():.0f}")


if __name__ == "__main__":
    main()
