"""make_train(cfg) -> a pure train(key): the whole run as one lax.scan, jittable and vmappable.

    key -> init (params, optimisers, buffer, envs)
        -> warm-up: random actions until at least `random_init_episodes` episodes are stored
        -> scan over evaluation periods:
             scan over iterations: collect num_envs x steps_per_iteration env steps with
                                   the behaviour policy (the algorithm's), then K updates
             deterministic evaluation, period metrics
        -> TrainOutput(params, metrics)

That is the off-policy loop shape. An on-policy algorithm (its record's on_policy) has
no buffer and no warm-up, and its iteration is a rollout and the updates on it:
PPO's epochs (cosil_jax/training/on_policy.py), or DPFRL's A2C step on its particle belief
(cosil_jax/training/dpfrl.py); everything around the iteration is shared.

`jax.vmap(train)(keys)` is a seed sweep in one compile, and
`jax.vmap(train)(keys, None, hyper)` with hyper = {"Dbar": [...], ...} (one value per run;
cosil_jax/core/hyper.py names the settings allowed) a hyper-parameter grid in one compile. A `reporter` (host side, see
cosil_jax/tools/reporting.py) receives progress and evaluation records through
jax.debug.callback; the pure API passes none and the returned arrays are the record.

Resuming: the reporter also receives the whole TrainState after each evaluation.
make_train(cfg, start_eval=k + 1) builds train(key, state) that continues from the state
saved after evaluation k, with the same per-period keys, so for envs inside XLA the
continued run equals the uninterrupted one bit for bit. A host env's instances
(cosil_jax/envs/bridge.py) cannot be saved: resuming restarts them, and each env's running
episode is dropped (its buffer slot is rewritten by the next episode).
"""
import math
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
from jax import lax

from cosil_jax.algorithms.registry import Algorithm, get_algorithm
from cosil_jax.core.config import Config, ConfigError
from cosil_jax.core.hyper import with_values
from cosil_jax.envs import env_from_config
from cosil_jax.envs.adapters import ObservePreviousReward
from cosil_jax.nets.networks import Networks, networks_for_env
from cosil_jax.nets.particle_belief import make_belief_networks
from cosil_jax.nets.variational_model import make_vrm_networks
from cosil_jax.storage import buffer as buffer_lib
from cosil_jax.training import dpfrl, on_policy, rollout, vrm
from cosil_jax.training.learner import LearnerState, make_learner


class TrainOutput(NamedTuple):
    params: dict  # {"actor": ..., "critic": ..., "log_alpha": ...}
    metrics: dict  # name -> [num_evals] arrays


class TrainState(NamedTuple):
    learner: LearnerState
    collector: rollout.Collector


class Reporter(NamedTuple):
    """Host callbacks. Both receive the run's id first, which names the run under vmap:
    its key, unless train was given a run_id."""

    progress: Callable  # (key, env_steps) every `progress_every` iterations
    evaluation: Callable  # (key, eval_index, metrics dict, TrainState) after each evaluation
    progress_every: int = 1
    # (key, env_steps, names) with the progress call, when train metrics (losses) became NaN
    # or inf since the previous one: the names of those metrics. None: not watched.
    diverged: Optional[Callable] = None

    @classmethod
    def silent(cls, progress_every: int = 1) -> "Reporter":
        """Callbacks that do nothing but are still compiled in, so that a program matches
        the reporting one (a non-writing process of a sweep; a benchmark of the program)."""
        def nothing(*args):
            return None
        return cls(progress=nothing, evaluation=nothing, progress_every=progress_every, diverged=nothing)


class RunShape(NamedTuple):
    """The static sizes of a run, derived once from the config."""

    warmup_steps: int  # per env
    iterations_per_eval: int
    num_evals: int
    updates_per_iteration: int
    capacity: int  # episodes in the buffer


class RunPlan(NamedTuple):
    """What make_train derives from a config, once, and passes down: the algorithm's
    record, the env, the networks, the learner and the run's static sizes."""

    algorithm: Algorithm
    env: object
    networks: Networks
    learner: object  # cosil_jax/training/learner.py's Learner, or an on-policy loop's
    shape: RunShape


def run_shape(cfg: Config, max_episode_steps: int) -> RunShape:
    """The static sizes of a run of cfg (for the tools; make_train derives them in plan_run)."""
    return _shape(cfg, get_algorithm(cfg.algo.name), max_episode_steps)


def _shape(cfg: Config, algorithm: Algorithm, max_episode_steps: int) -> RunShape:
    t = cfg.train
    if algorithm.on_policy:  # no buffer to fill
        updates = 1 if algorithm.particle_belief else cfg.algo.ppo_epochs * cfg.algo.num_minibatches
        return RunShape(warmup_steps=0, iterations_per_eval=t.eval_every // cfg.env_steps_per_iteration(),
                        num_evals=t.total_env_steps // t.eval_every, updates_per_iteration=updates, capacity=0)
    warmup_steps = math.ceil(t.random_init_episodes / t.num_envs) * max_episode_steps
    # No more episodes can finish than env steps are taken; a larger ring would be unused.
    most_episodes = t.num_envs * warmup_steps + t.total_env_steps + t.num_envs
    return RunShape(
        warmup_steps=warmup_steps,
        iterations_per_eval=t.eval_every // cfg.env_steps_per_iteration(),
        num_evals=t.total_env_steps // t.eval_every,
        updates_per_iteration=cfg.updates_per_iteration(),
        capacity=min(buffer_lib.capacity_for(t.buffer_size, max_episode_steps), most_episodes),
    )


def final_params(learner: LearnerState) -> dict:
    return {"actor": learner.actor, "critic": learner.critic, "log_alpha": learner.log_alpha}


def env_for(cfg: Config, algorithm: Algorithm):
    """cfg's env, as the algorithm observes it: VRM's models also see the previous reward."""
    env = env_from_config(cfg.env)
    return ObservePreviousReward(env) if algorithm.variational_models else env


def networks_for(cfg: Config, env, algorithm: Algorithm) -> Networks:
    """The networks of cfg's algorithm (ADVISOR's adds the pi_IL head, on-policy ones
    have a V(h) critic, DPFRL's are a particle belief with both heads, VRM's two models
    and a Markovian controller) for env (from env_for)."""
    if algorithm.variational_models:
        return make_vrm_networks(cfg.network, env.observation_size, env.action_size)
    if algorithm.particle_belief:
        return make_belief_networks(cfg.network, env.observation_size, env.action_size, env.discrete)
    return networks_for_env(cfg.network, env, il_head=algorithm.il_head, state_value=algorithm.on_policy)


def _on_policy_loop(algorithm):
    """The module of an on-policy algorithm's iteration: init_collector, restart_envs,
    make_learner and make_advance."""
    return dpfrl if algorithm.particle_belief else on_policy


def plan_run(cfg: Config) -> RunPlan:
    """The RunPlan of cfg: the one place where the algorithm's name is looked up."""
    algorithm = get_algorithm(cfg.algo.name)
    env = env_for(cfg, algorithm)
    networks = networks_for(cfg, env, algorithm)
    if algorithm.on_policy:
        learner = _on_policy_loop(algorithm).make_learner(networks, cfg, algorithm)
    else:
        off_policy = vrm.make_learner if algorithm.variational_models else make_learner
        learner = off_policy(networks, cfg, algorithm, env.max_episode_steps)
    return RunPlan(algorithm, env, networks, learner, _shape(cfg, algorithm, env.max_episode_steps))


def _initial_state(cfg: Config, plan: RunPlan, k_init: jax.Array, k_env: jax.Array, hyper=None) -> TrainState:
    """Fresh learner and collector (empty buffer, envs reset), before the warm-up."""
    algorithm, env, networks, learner, shape = plan
    if algorithm.on_policy:
        collector = _on_policy_loop(algorithm).init_collector(env, networks, k_env, cfg.train.num_envs)
    else:
        collector = rollout.init_collector(env, networks, k_env, cfg.train.num_envs, shape.capacity)
    return TrainState(learner.init(k_init, hyper), collector)


def make_train(cfg: Config, reporter: Optional[Reporter] = None, start_eval: int = 0) -> Callable[..., TrainOutput]:
    """train(key) -> TrainOutput; with start_eval > 0, train(key, state) continues a run
    from the TrainState it had after evaluation start_eval - 1, and the metrics cover
    evaluations start_eval.. only."""
    plan = plan_run(cfg)
    algorithm, env, networks, learner, shape = plan
    if algorithm.uses_expert and not getattr(env, "has_expert", True):
        raise ConfigError(f"algo.name: {cfg.algo.name} imitates the state expert, and {cfg.env.name} was built "
                          f"without one (env.kwargs {cfg.env.kwargs}); use sac or td3, or give it an expert")
    tc = cfg.train
    warmup_env_steps = shape.warmup_steps * tc.num_envs
    if not 0 <= start_eval < shape.num_evals:
        raise ConfigError(f"start_eval {start_eval} is outside this run's {shape.num_evals} evaluations")

    def progress(env_steps):
        """The fraction of the run's env steps (after the warm-up) taken so far."""
        return (env_steps - warmup_env_steps).astype(jnp.float32) / tc.total_env_steps

    def collect(hyper, params, collector, key, steps, random_actions):
        algo = with_values(cfg.algo, hyper)

        def behaviour(key, out, expert_action, env_steps):
            return algorithm.explore(networks, algo, key, out, expert_action, progress(env_steps))

        def step(c, k):
            return rollout.collect_step(env, networks, params, c, k, random_actions, behaviour), None

        return lax.scan(step, collector, jax.random.split(key, steps))[0]

    sample = buffer_lib.sample_transitions if tc.sample == "transitions" else buffer_lib.sample_episodes

    def update(hyper, learner_state, collector, key):
        buffer, now = collector.buffer, progress(collector.env_steps)

        def one(ls, k):
            k_sample, k_update = jax.random.split(k)
            batch = sample(buffer, k_sample, tc.batch_size)
            return learner.update(ls, batch, k_update, now, hyper)

        learner_state, metrics = lax.scan(one, learner_state, jax.random.split(key, shape.updates_per_iteration))
        return learner_state, jax.tree.map(jnp.mean, metrics)

    def off_policy_advance(hyper, learner_state, collector, key):
        k_collect, k_update = jax.random.split(key)
        collector = collect(hyper, learner_state.actor, collector, k_collect, tc.steps_per_iteration, False)
        learner_state, metrics = update(hyper, learner_state, collector, k_update)
        return learner_state, collector, metrics

    advance = (_on_policy_loop(algorithm).make_advance(env, networks, cfg, learner) if algorithm.on_policy
               else off_policy_advance)

    def iteration(run_id, hyper, state: TrainState, nonfinite, inputs):
        """One iteration. nonfinite: a bitmask over the train metrics' sorted names of those
        that were NaN or inf in an iteration since the last progress report, which carries it
        to the reporter's `diverged` (which raises, in the CLI's): so a run stops within one
        progress period of the update where a loss diverged, and saves nothing from then on."""
        index, key = inputs
        learner_state, collector, metrics = advance(hyper, state.learner, state.collector, key)
        if reporter is not None:
            names = sorted(metrics)
            if reporter.diverged is not None:
                assert len(names) < 31, names  # one bit each in a non-negative int32
                for bit, name in enumerate(names):
                    nonfinite = nonfinite | jnp.where(jnp.all(jnp.isfinite(metrics[name])), 0, 1 << bit)

            def on_host(rid, steps, bits):
                if int(bits):
                    reporter.diverged(rid, steps, [n for i, n in enumerate(names) if int(bits) >> i & 1])
                reporter.progress(rid, steps)

            def report(bits):
                jax.debug.callback(on_host, run_id, collector.env_steps, bits)
                return jnp.zeros_like(bits)

            # The predicate is the same for every vmapped run: a cond, not a select.
            nonfinite = lax.cond((index + 1) % reporter.progress_every == 0, report, lambda bits: bits, nonfinite)
        return (TrainState(learner_state, collector), nonfinite), metrics

    def eval_period(run_id, hyper, state: TrainState, inputs):
        eval_index, key = inputs
        k_iter, k_eval = jax.random.split(key)
        index = eval_index * shape.iterations_per_eval + jnp.arange(shape.iterations_per_eval)
        (state, _), metrics = lax.scan(
            lambda c, x: iteration(run_id, hyper, *c, x), (state, jnp.int32(0)),
            (index, jax.random.split(k_iter, shape.iterations_per_eval)),
        )
        evaluation = rollout.evaluate_policy(env, networks, state.learner.actor, k_eval, tc.num_eval_episodes)
        record = {
            "env_steps": state.collector.env_steps,
            "episodes": state.collector.episodes,
            "eval/return": evaluation["return"],
            "eval/success": evaluation["success"],
            **{f"train/{k}": jnp.mean(v) for k, v in metrics.items()},
        }
        if reporter is not None:
            jax.debug.callback(reporter.evaluation, run_id, eval_index, record, state)
        return state, record

    def init(key: jax.Array, hyper) -> TrainState:
        k_init, k_env, k_warm, _ = jax.random.split(key, 4)
        state = _initial_state(cfg, plan, k_init, k_env, hyper)
        if shape.warmup_steps == 0:  # on-policy
            return state
        collector = collect(hyper, state.learner.actor, state.collector, k_warm, shape.warmup_steps, True)
        learner_state = state.learner
        if learner.after_warmup is not None:
            learner_state = learner.after_warmup(learner_state, collector.buffer, jax.random.fold_in(k_warm, 1), hyper)
        return TrainState(learner_state, collector)

    def train(key: jax.Array, state: Optional[TrainState] = None, hyper: Optional[dict] = None,
              run_id=None) -> TrainOutput:
        """hyper: traced values of shape-free algo settings (cosil_jax/core/hyper.py) that
        replace the config's, so that a grid over them is one vmapped program; run_id:
        what the reporter's callbacks receive to tell runs apart (default: the key)."""
        if (state is None) != (start_eval == 0):
            raise ValueError("train(key) starts a run; train(key, state) continues one (make_train's start_eval > 0)")
        run_id = key if run_id is None else run_id
        k_train = jax.random.split(key, 4)[3]
        if state is None:
            state = init(key, hyper)
        elif rollout.is_host_env(env):
            restart_key = jax.random.fold_in(key, start_eval)
            restart = _on_policy_loop(algorithm).restart_envs if algorithm.on_policy else rollout.restart_envs
            state = state._replace(collector=restart(env, networks, state.collector, restart_key))
        state, metrics = lax.scan(
            lambda s, x: eval_period(run_id, hyper, s, x), state,
            (jnp.arange(start_eval, shape.num_evals), jax.random.split(k_train, shape.num_evals)[start_eval:]),
        )
        return TrainOutput(params=final_params(state.learner), metrics=metrics)

    return train


def params_template(cfg: Config) -> dict:
    """The shapes of the params cfg's training saves: the template to restore a checkpoint."""
    return final_params(train_state_template(cfg).learner)


def train_state_template(cfg: Config) -> TrainState:
    """The shapes and dtypes of cfg's TrainState, computed abstractly (no env is stepped):
    the template to restore a saved one."""
    plan = plan_run(cfg)
    return jax.eval_shape(lambda key: _initial_state(cfg, plan, key, key), jax.random.PRNGKey(0))


def make_evaluate(cfg: Config, num_episodes: int = 100) -> Callable[[dict, jax.Array], dict]:
    """A compiled-once evaluator: (params, key) -> {"success": ..., "return": ...}."""
    algorithm = get_algorithm(cfg.algo.name)
    env = env_for(cfg, algorithm)
    networks = networks_for(cfg, env, algorithm)
    run = jax.jit(lambda p, k: rollout.evaluate_policy(env, networks, p, k, num_episodes))
    return lambda params, key: {k: float(v) for k, v in run(params["actor"], key).items()}


def evaluate(cfg: Config, params: dict, key: jax.Array, num_episodes: int = 100) -> dict:
    """Deterministic evaluation of trained params: {"success": ..., "return": ...}."""
    return make_evaluate(cfg, num_episodes)(params, key)
