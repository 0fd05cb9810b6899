"""The cost of one VRM env step beside COSIL's, on Car-Flag's reference shapes.

    python benchmarks/vrm_step.py [--repeats 10]

Times, calls alternated (best and median of --repeats), one seed, full-length episodes:
- COSIL: one update (B = 32 episodes of 161 rows, GRU(128)), which the reference does per
  env step;
- VRM (configs/car_flag/vrm.yaml): one update without the keep-learning model's (the SAC
  update on 4 windows of 64 rows, with both models filtering the 4 sampled episodes),
  one with it, and the first-impression model's pretraining update;
- one env step of acting for each (the policy, and for VRM both models' filter steps).
Per env step, VRM does one SAC update and a fifth of a KLM update; COSIL one update.

    python benchmarks/vrm_step.py --seeds 2 [--repeats 10]

Times the VRM update of that many seeds vmapped, as a sweep runs it, when the KLM is due and
when it is not, beside the same update with a plain lax.cond for the KLM's branch (under
vmap it computes the branch at every update: cosil_jax/training/due_cond.py).
"""
import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
from jax import lax

import cosil_jax as cj
from cosil_jax.core.batch import Batch
from cosil_jax.training import rollout
from cosil_jax.training import vrm as vrm_training
from cosil_jax.training.train import plan_run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from throughput import make_update, timed_interleaved  # noqa: E402  (benchmarks/throughput.py)


def episodes(obs_size: int, batch: int, rows: int = 161) -> Batch:
    key = jax.random.PRNGKey(0)
    return Batch(obs=jax.random.normal(key, (batch, rows, obs_size)), state=jnp.zeros((batch, rows, 3)),
                 action=jnp.tanh(jax.random.normal(key, (batch, rows, 1))), reward=jnp.zeros((batch, rows)),
                 terminal=jnp.zeros((batch, rows)), expert_action=jnp.zeros((batch, rows, 1)),
                 length=jnp.full((batch,), rows - 1, jnp.int32))


def acting(plan, params):
    """One env step's policy (and filter) computation for all of the plan's envs."""
    num_envs = 1
    actor = rollout.initial_actor_state(plan.networks, num_envs)
    obs = jnp.zeros((num_envs, plan.env.observation_size))
    step = jax.jit(lambda p, a, k: rollout.policy_step(plan.networks, p, a, obs, lambda out: out[0], k))
    key = jax.random.PRNGKey(1)
    return lambda: step(params, actor, key)


def sweep(seeds: int, repeats: int):
    """The vmapped VRM update, KLM due and not, with due_cond and with a plain lax.cond."""
    cfg = cj.load_config("configs/car_flag/vrm.yaml")
    key = jax.random.PRNGKey(0)
    stack = lambda tree: jax.tree.map(lambda x: jnp.broadcast_to(x, (seeds,) + jnp.shape(x)), tree)  # noqa: E731
    fns = {}
    for name, cond in (("due_cond", vrm_training.due_cond), ("lax.cond", lambda p, t, f, *ops: lax.cond(p, t, f, *ops))):
        plan = plan_run(cfg)
        state = plan.learner.init(key)
        batch = stack(episodes(plan.env.observation_size, 4))
        keys = jax.random.split(key, seeds)
        update = jax.jit(jax.vmap(plan.learner.update, in_axes=(0, 0, 0, None)))
        for due, count in (("KLM due", 0), ("KLM not due", 1)):
            st = stack(state._replace(sac=state.sac._replace(updates=jnp.full((), count, jnp.int32))))
            original, vrm_training.due_cond = vrm_training.due_cond, cond  # read when the update is traced
            try:
                compiled = update.lower(st, batch, keys, 0.5).compile()
            finally:
                vrm_training.due_cond = original
            fns[f"{seeds} seeds, {due}, {name}"] = (lambda c, a: lambda: c(*a))(compiled, (st, batch, keys, 0.5))
    times = timed_interleaved(fns, repeats)
    print(f"{'what':50s} {'best ms':>9s} {'median ms':>10s}")
    for name, (best, median) in times.items():
        print(f"{name:50s} {best * 1e3:9.1f} {median * 1e3:10.1f}")
    for name in ("due_cond", "lax.cond"):
        due, not_due = (times[f"{seeds} seeds, KLM {d}, {name}"][1] for d in ("due", "not due"))
        print(f"per env step, {name}: {(4 * not_due + due) / 5 * 1e3:.1f} ms (four updates without the KLM, one with)")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--seeds", type=int, default=1, help="time the vmapped update of this many seeds instead")
    args = parser.parse_args()
    if args.seeds > 1:
        return sweep(args.seeds, args.repeats)
    vrm_plan = plan_run(cj.load_config("configs/car_flag/vrm.yaml"))
    cosil_plan = plan_run(cj.load_config("configs/car_flag/cosil.yaml"))
    key = jax.random.PRNGKey(0)
    state = vrm_plan.learner.init(key)
    batch = episodes(vrm_plan.env.observation_size, 4)
    update = jax.jit(vrm_plan.learner.update)
    # The KLM trains where the SAC learner's update count is a multiple of the period.
    with_klm = state._replace(sac=state.sac._replace(updates=jnp.zeros((), jnp.int32)))
    without = state._replace(sac=state.sac._replace(updates=jnp.ones((), jnp.int32)))
    from cosil_jax.storage.buffer import EpisodeBuffer
    buffer = EpisodeBuffer(obs=batch.obs, state=batch.state, expert_action=batch.expert_action, action=batch.action,
                           reward=batch.reward, terminal=batch.terminal, length=batch.length,
                           next_slot=jnp.zeros((), jnp.int32))
    cfg_one = cj.load_config("configs/car_flag/vrm.yaml", {"algo.fim_pretrain_updates": 1})
    pretrain = jax.jit(plan_run(cfg_one).learner.after_warmup)
    cosil_params = cosil_plan.learner.init(key).actor
    fns = {
        "COSIL update (B=32 x 161, GRU 128)": make_update(160, 1),
        "VRM update, SAC only (4 windows of 64; models filter 4 x 161)": lambda: update(without, batch, key, 0.5),
        "VRM update, SAC and KLM": lambda: update(with_klm, batch, key, 0.5),
        "VRM FIM pretraining update": lambda: pretrain(state, buffer, key),
        "COSIL acting, one env step": acting(cosil_plan, cosil_params),
        "VRM acting, one env step": acting(vrm_plan, state.actor),
    }
    times = timed_interleaved(fns, args.repeats)
    print(f"{'what':66s} {'best ms':>9s} {'median ms':>10s}")
    for name, (best, median) in times.items():
        print(f"{name:66s} {best * 1e3:9.1f} {median * 1e3:10.1f}")
    median = {name: m for name, (_, m) in times.items()}
    names = list(fns)
    vrm_step = median[names[1]] + (median[names[2]] - median[names[1]]) / 5 + median[names[5]]
    cosil_step = median[names[0]] + median[names[4]]
    print(f"\nper env step: VRM {vrm_step * 1e3:.1f} ms (SAC update + a fifth of the KLM's + acting), "
          f"COSIL {cosil_step * 1e3:.1f} ms (one update + acting): {vrm_step / cosil_step:.2f}x")


if __name__ == "__main__":
    main()
