"""What a Bumps-2D policy does at each saved checkpoint of a run: which bumps it touches,
whether it stays on the bigger one before it has touched the smaller (the expert's habit,
which never pays), and how it ends its failed episodes.

    python scripts/bumps_2d_behaviour.py RUN_DIR [RUN_DIR ...] [--episodes 200] [--steps S ...]

Deterministic episodes (the policy's mode, as in evaluation) from reset key 0, the same
episodes for every checkpoint. Per seed and checkpoint it prints:
- success, and the fractions of episodes that touch the bigger bump, the smaller, both;
- early stay: the fraction of episodes with a Stay on the bigger bump before the smaller
  was touched (unpaid; the expert does it whenever it reaches the bigger bump first);
- stuck: the fraction that time out standing on the bigger bump (Stay at their last step);
- after both: success among the episodes that touched both bumps;
- stay prob: the policy's mean probability of Stay on the bigger bump, before and after
  the smaller was touched (the steps where the expert says Stay);
- Q early: on the bigger bump before the smaller was touched, the critic's min-twin
  Q(h, Stay) and its best Q(h, move): what leaving is worth to the critic (BC has no
  trained critic: its Q columns mean nothing);
- the training alpha and D that metrics.csv recorded at the same evaluation.
"""
import argparse
from pathlib import Path

import jax
import jax.numpy as jnp

from cosil_jax.algorithms.actor_critic import masked_mean, previous_actions
from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.cli.run_dirs import run_config
from cosil_jax.envs import env_from_config
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.training.rollout import initial_actor_state, policy_step
from cosil_jax.training.train import networks_for
from envs_mjx.bumps_2d import STAY
from probe_runs import checkpoints, train_columns


def make_probe(cfg, num_episodes: int):
    env = env_from_config(cfg.env)
    networks = networks_for(cfg, env, get_algorithm(cfg.algo.name))

    def probe(actor_params, critic_params, key):
        state = jax.vmap(env.reset)(jax.random.split(key, num_episodes))
        actor = initial_actor_state(networks, num_episodes)

        def step(carry, _):
            state, actor, alive = carry
            outs = {}

            def choose(out):
                outs["logits"] = out
                return policy_mode(networks, out)

            obs = state.obs
            action, actor = policy_step(networks, actor_params, actor, obs, choose)
            info = state.info
            on_big = jnp.all(info["cell"] == info["bumps"][:, 0], axis=-1)  # before this step's action
            small_known = info["touched"][:, 1]
            p_stay = jax.nn.softmax(outs["logits"])[:, STAY]
            state = jax.vmap(env.step)(state, action)
            record = (alive, on_big, small_known, p_stay, action == STAY, state.info["touched"], state.info["success"],
                      obs, action)
            return (state, actor, alive * (1.0 - state.done)), record

        init = (state, actor, jnp.ones(num_episodes))
        _, (alive, on_big, small_known, p_stay, stay, touched, paid_now, obs, actions) = jax.lax.scan(
            step, init, None, length=env.max_episode_steps)
        # The critic's twin Q over all actions along the same episodes, min over the twins.
        prev = previous_actions(jax.nn.one_hot(actions, networks.action_size))
        q = jnp.min(networks.q_all(critic_params, networks.critic_hidden(critic_params, prev, obs)), axis=0)
        live = alive > 0  # [T, N]: the steps each episode took (the env steps on after its end)
        big_touched = jnp.any(live & touched[..., 0], axis=0)
        small_touched = jnp.any(live & touched[..., 1], axis=0)
        paid = jnp.any(live & (paid_now > 0), axis=0)
        early = live & on_big & ~small_known
        late = live & on_big & small_known
        early_stay = jnp.any(early & stay, axis=0)
        # Timed out with a Stay on the bigger bump at the last step.
        last = jnp.sum(alive, axis=0).astype(jnp.int32) - 1
        at_last = jnp.arange(alive.shape[0])[:, None] == last[None]
        stuck = ~paid & jnp.any(at_last & on_big & stay, axis=0)

        def frac(x):
            return jnp.mean(x.astype(jnp.float32))

        def mean_over(x, where):
            return masked_mean(x, where.astype(jnp.float32))

        both = big_touched & small_touched
        return {
            "success": frac(paid),
            "big": frac(big_touched),
            "small": frac(small_touched),
            "both": frac(both),
            "early_stay": frac(early_stay),
            "stuck": frac(stuck),
            "after_both": mean_over(paid.astype(jnp.float32), both),
            "p_stay_early": mean_over(p_stay, early),
            "p_stay_late": mean_over(p_stay, late),
            "q_stay_early": mean_over(q[..., STAY], early),
            "q_move_early": mean_over(jnp.max(q[..., :STAY], axis=-1), early),
        }

    return jax.jit(probe)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--steps", type=int, nargs="*", help="only these checkpoints (env steps)")
    args = parser.parse_args()
    columns = ("success", "big", "small", "both", "early_stay", "stuck", "after_both", "p_stay_early", "p_stay_late",
               "q_stay_early", "q_move_early")
    for run in map(Path, args.runs):
        cfg, _ = run_config(run)
        probe = make_probe(cfg, args.episodes)
        print(f"## {run} ({cfg.algo.name}, {cfg.network.rnn})")
        print("| seed | env steps | " + " | ".join(columns) + " | train alpha | train D |")
        print("| --- " * (len(columns) + 4) + "|")
        for seed, step, params, row in checkpoints(run, args.steps):
            m = {k: float(v) for k, v in probe(params["actor"], params["critic"], jax.random.PRNGKey(0)).items()}
            train = train_columns(row)
            print(f"| {seed} | {step} | " + " | ".join(f"{m[c]:.2f}" for c in columns)
                  + f" | {train[0]} | {train[1]} |", flush=True)


if __name__ == "__main__":
    main()
