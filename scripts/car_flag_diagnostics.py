"""What a Car-Flag policy does at each saved checkpoint of a run: how often it visits the
blue zone, how often it then reaches green, its Gaussian's log-std and mean, beside the
training alpha and D that metrics.csv recorded at the same evaluation; and, for an
algorithm with a critic, which way that critic pulls the actions, at the first step and
along the episodes.

    python scripts/car_flag_diagnostics.py RUN_DIR [RUN_DIR ...] [--episodes 200]

Deterministic episodes (the policy's mode, as in evaluation) from reset key 0, the same
episodes for every checkpoint. Per seed and checkpoint it prints: success, the fraction
of episodes that visit the zone, success among those that visit, the mean log-std and
the mean |pre-tanh mean| over the steps before the episode ends, and D on those steps.

The critic columns ask whether the critic already prefers the zone-first route (the zone
is right of every start, x in [-0.2, 0.2]; green is left or right at random and unseen at
the start, so the expert's first action is +-1 at random): at the first step, the actor's
action a_0 (the share of starts where it is > 0, rightward), the share where dQ/da at
a_0 > 0 (the actor's gradient pushes it right, toward the zone), and the mean of Q(h_0, +1) - Q(h_0, -1), Q being the smaller of
the twin critics, as the actor's loss takes it. Then along the episodes: the share of the
steps before the first zone visit where dQ/da > 0, and, over the steps of the episodes that
never visit, that share beside the share of rightward actions. A critic that pushes right
while the actor does not go there points at the actor's update; one that does not, at what
it has seen. Last, for COSIL, whose actor loss per step is alpha D - Q: the mean size over
the steps of the critic's pull on the pre-tanh mean (|dQ/da| times tanh' at the mode's
action) beside the imitation term's (alpha |dD/dmean|, at the training alpha of the same
evaluation), and the critic's share of the two.
"""
import argparse
from pathlib import Path

import jax
import jax.numpy as jnp

from cosil_jax.algorithms.divergence import divergence
from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.cli.run_dirs import run_config
from cosil_jax.envs import env_from_config
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.training.rollout import initial_actor_state, policy_step
from cosil_jax.training.train import networks_for
from envs_mjx.car_flag import ZONE_CENTER, ZONE_HALF_WIDTH
from probe_runs import checkpoints, train_columns


def critic_pull(networks, critic_params, obs, action):
    """Along [T, N] histories of the deterministic policy: dQ/da at the action taken, and at
    the first step Q(h_0, +1) - Q(h_0, -1), Q the smaller twin, as the actor's loss takes it."""
    prev_action = jnp.concatenate([jnp.zeros_like(action[:1]), action[:-1]])  # zeros first, as the rollout starts
    hs = networks.critic_hidden(critic_params, prev_action, obs)

    def q_min(h, a):
        return jnp.min(networks.q(critic_params, h, a), axis=0)

    grad = jax.grad(lambda a: jnp.sum(q_min(hs, a)))(action)  # each step's Q reads its own a only
    ones = jnp.ones_like(action[0])
    return grad[..., 0], q_min(hs[0], ones) - q_min(hs[0], -ones)


def make_probe(cfg, num_episodes: int):
    env = env_from_config(cfg.env)
    algorithm = get_algorithm(cfg.algo.name)
    networks = networks_for(cfg, env, algorithm)
    form = cfg.algo.divergence

    def probe(params, key):
        actor_params = params["actor"]
        state = jax.vmap(env.reset)(jax.random.split(key, num_episodes))
        actor = initial_actor_state(networks, num_episodes)

        def step(carry, _):
            state, actor, alive, visited, success = carry
            outs = {}

            def choose(out):
                outs["out"] = out
                return policy_mode(networks, out)  # deterministic, as in evaluation

            action, actor = policy_step(networks, actor_params, actor, state.obs, choose)
            mean, log_std = outs["out"]
            expert = state.info["expert_action"]
            d = divergence(expert, mean, form)
            # dD/dmean: the imitation term's pull on the mean, which COSIL's actor weighs by alpha.
            d_grad = jax.grad(lambda m: jnp.sum(divergence(expert, m, form)))(mean)[:, 0]
            record = (alive, log_std[:, 0], jnp.abs(mean[:, 0]), d, state.obs, action, alive * (1.0 - visited), d_grad)
            state = jax.vmap(env.step)(state, action)
            x = state.pipeline_state.qpos[:, 0]
            visited = visited | ((jnp.abs(x - ZONE_CENTER) <= ZONE_HALF_WIDTH) & (alive > 0))
            success = jnp.maximum(success, alive * state.info["success"])
            alive = alive * (1.0 - state.done)
            return (state, actor, alive, visited, success), record

        init = (state, actor, jnp.ones(num_episodes), jnp.zeros(num_episodes, bool), jnp.zeros(num_episodes))
        (_, _, _, visited, success), (alive, log_std, abs_mean, d, obs, actions, before_zone, d_grad) = jax.lax.scan(
            step, init, None, length=env.max_episode_steps)
        steps = jnp.sum(alive)

        def over_steps(x):
            return jnp.sum(alive * x) / steps

        visits = jnp.mean(visited)
        pull = {"a0_right": jnp.mean(actions[0] > 0)}
        if algorithm.critic:
            grad, q_gap0 = critic_pull(networks, params["critic"], obs, actions)
            never = before_zone * (1.0 - visited)  # the steps of episodes that never visit

            def share(mask, x):
                return jnp.sum(mask * x) / jnp.maximum(jnp.sum(mask), 1)

            pull.update(dq_da_right=jnp.mean(grad[0] > 0), q_right_minus_left=jnp.mean(q_gap0),
                        right_before_zone=share(before_zone, grad > 0), right_if_never=share(never, grad > 0),
                        actor_right_if_never=share(never, actions[..., 0] > 0),
                        # The critic's pull on the pre-tanh mean: dQ/da times tanh' at the mode's action.
                        abs_dq_dmean=over_steps(jnp.abs(grad * (1.0 - actions[..., 0] ** 2))),
                        abs_dd_dmean=over_steps(jnp.abs(d_grad)))
        return {
            "success": jnp.mean(success),
            "zone_visits": visits,
            "success_if_visited": jnp.sum(success * visited) / jnp.maximum(jnp.sum(visited), 1),
            "log_std": over_steps(log_std),
            "abs_mean": over_steps(abs_mean),
            "D": over_steps(d),
            **pull,
        }

    return jax.jit(probe)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--steps", type=int, nargs="*", help="only these checkpoints (env steps)")
    args = parser.parse_args()
    for run in map(Path, args.runs):
        cfg, _ = run_config(run)
        probe = make_probe(cfg, args.episodes)
        print(f"## {run} ({cfg.algo.name}, D {cfg.algo.divergence}, {cfg.network.rnn})")
        print("| seed | env steps | success | zone visits | success if visited | log-std | abs mean | D | train alpha | train D "
              "| a_0 > 0 | dQ/da > 0 at a_0 | Q(+1) - Q(-1) at h_0 | dQ/da > 0 before the zone "
              "| never visiting: dQ/da > 0 | never visiting: a > 0 | abs dQ/dmean | alpha abs dD/dmean | critic's share |")
        print("| --- " * 19 + "|")
        for seed, step, params, row in checkpoints(run, args.steps):
            m = {k: float(v) for k, v in probe(params, jax.random.PRNGKey(0)).items()}
            train = train_columns(row)
            # COSIL's actor loss per step is alpha D - Q: the two pulls on its mean, at the training alpha.
            pulls = "| - | - | - |"
            if cfg.algo.name == "cosil" and row.get("train/alpha"):  # COSIL has a critic, so the pulls are in m
                q_pull, d_pull = m["abs_dq_dmean"], float(row["train/alpha"]) * m["abs_dd_dmean"]
                pulls = f"| {q_pull:.3f} | {d_pull:.3f} | {q_pull / max(q_pull + d_pull, 1e-12):.2f} |"
            print(f"| {seed} | {step} | {m['success']:.2f} | {m['zone_visits']:.2f} | {m['success_if_visited']:.2f} "
                  f"| {m['log_std']:.2f} | {m['abs_mean']:.2f} | {m['D']:.3f} | {train[0]} | {train[1]} "
                  f"| {m['a0_right']:.2f} | {m.get('dq_da_right', float('nan')):.2f} "
                  f"| {m.get('q_right_minus_left', float('nan')):+.3f} | {m.get('right_before_zone', float('nan')):.2f} "
                  f"| {m.get('right_if_never', float('nan')):.2f} | {m.get('actor_right_if_never', float('nan')):.2f} {pulls}")


if __name__ == "__main__":
    main()
