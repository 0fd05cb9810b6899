"""VRM's learner: SAC on two variational recurrent models, in the off-policy loop.

The loop (cosil_jax/training/train.py) collects and samples episodes as for SAC; this
learner turns each sampled batch of episodes into what VRM trains on:

  - a window of `model_window` rows per episode, from a start drawn uniformly among those
    that fit, after a burn-in of up to `model_burn_in` rows that is filtered without
    gradient; the rows before the burn-in restart from a zero state (resets);
  - the first-impression model (FIM) is trained for `fim_pretrain_updates` updates once
    the warm-up has filled the buffer (after_warmup), then never again;
  - every update is one SAC update of the controller on S_t = [d_fim_t, d_klm_t, x_t] over
    the windows, the models' states stopped; every `klm_update_period`-th update also
    trains the keep-learning model (KLM) on the same windows. The authors' code draws that
    KLM update with probability 0.2 per env step; a fixed period keeps the rate without
    the variance, and the update is a branch that is computed only when it is due, also
    in a seed sweep (cosil_jax/training/due_cond.py: there lax.cond would compute it at
    every update).

Departures from the authors' code (docs/method.md#vrm): the decoder reads the posterior's
sample (nets/variational_model.py) and the burn-in filters the whole burn-in window
(theirs runs one step); the controller's critic is SAC's twin Q with a learned
temperature (their code keeps SAC-v1's V network as well).
"""
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax import lax

from cosil_jax.algorithms.actor_critic import previous_actions
from cosil_jax.algorithms.registry import Algorithm
from cosil_jax.algorithms.vrm import elbo_terms, negative_elbo
from cosil_jax.core.batch import Batch
from cosil_jax.core.config import Config
from cosil_jax.nets.variational_model import VariationalModel, VRMNetworks, filter_sequence, init_model, \
    initial_carry
from cosil_jax.storage import buffer as buffer_lib
from cosil_jax.training.due_cond import due_cond
from cosil_jax.training.learner import Learner, LearnerState, make_learner as make_controller_learner

MODELS = ("fim", "klm")


class VRMLearnerState(NamedTuple):
    sac: LearnerState  # the controller's SAC learner, on the models' states
    models: dict  # {"fim": params, "klm": params}
    model_opt: dict  # their Adam states

    # What the loop and the checkpoints read of a learner: the acting params hold the
    # models, so that a saved policy can be evaluated and rendered on its own.
    @property
    def actor(self) -> dict:
        return {"models": self.models, "policy": self.sac.actor}

    @property
    def critic(self) -> dict:
        return self.sac.critic

    @property
    def log_alpha(self) -> jax.Array:
        return self.sac.log_alpha

    @property
    def updates(self) -> jax.Array:
        return self.sac.updates


class Windows(NamedTuple):
    """Where each sampled episode is trained, [T+1, B] masks over its rows."""

    start: jax.Array  # [B] first row of the window
    loss: jax.Array  # rows of the window that hold observations
    resets: jax.Array  # the row where the burn-in starts from a zero state
    stops: jax.Array  # the window's first row: no gradient into the state entering it


def choose_windows(key: jax.Array, length: jax.Array, rows: int, window: int, burn_in: int) -> Windows:
    """Windows over episodes of `length` transitions (rows 0..length valid)."""
    last_start = jnp.maximum(length + 1 - window, 0)
    start = jnp.floor(jax.random.uniform(key, length.shape) * (last_start + 1)).astype(jnp.int32)
    start = jnp.minimum(start, last_start)
    t = jnp.arange(rows)[:, None]
    loss = (t >= start) & (t < start + window) & (t <= length)
    return Windows(start, loss.astype(jnp.float32), (t == jnp.maximum(start - burn_in, 0)).astype(jnp.float32),
                   (t == start).astype(jnp.float32))


def window_batch(batch: Batch, features: jax.Array, windows: Windows, window: int) -> Batch:
    """The controller's batch, batch-major [B, window + 1, ...]: each episode's transitions
    from its window's start, at most `window` of them, with S_t as the observation."""
    rows = jnp.minimum(windows.start[:, None] + jnp.arange(window + 1), batch.obs.shape[1] - 1)

    def take(x):
        return jnp.take_along_axis(x, rows.reshape(rows.shape + (1,) * (x.ndim - 2)), axis=1)

    return Batch(obs=take(jnp.swapaxes(features, 0, 1)), state=take(batch.state), action=take(batch.action),
                 reward=take(batch.reward), terminal=take(batch.terminal), expert_action=take(batch.expert_action),
                 length=jnp.clip(batch.length - windows.start, 0, window))


def make_learner(networks: VRMNetworks, cfg: Config, algorithm: Algorithm, max_episode_steps: int) -> Learner:
    """Learner(init, update, after_warmup) of VRM: update takes the loop's batch-major batch
    of whole episodes."""
    model, a = networks.model, cfg.algo
    controller = make_controller_learner(networks.controller, cfg, algorithm, a.model_window)
    optimiser = optax.adam(a.model_lr)

    def init(key: jax.Array, hyper=None) -> VRMLearnerState:
        k_sac, *k_models = jax.random.split(key, 1 + len(MODELS))
        models = {name: init_model(model, k) for name, k in zip(MODELS, k_models)}
        return VRMLearnerState(controller.init(k_sac, hyper), models,
                               {name: optimiser.init(p) for name, p in models.items()})

    def model_inputs(batch: Batch):
        """[T+1, B, ...] previous actions and observations x_t of a batch-major batch."""
        xs = jnp.swapaxes(batch.obs, 0, 1).astype(jnp.float32)
        return previous_actions(jnp.swapaxes(batch.action, 0, 1)), xs

    def model_loss(params, batch, windows, key):
        prev_actions, xs = model_inputs(batch)
        noise = jax.random.normal(key, xs.shape[:2] + (model.config.vrm_latent,))
        return negative_elbo(model, params, prev_actions, xs, windows.loss, noise, windows.resets, windows.stops)

    def train_model(name, state: VRMLearnerState, batch: Batch, windows: Windows, key):
        (loss, _), grads = jax.value_and_grad(model_loss, has_aux=True)(state.models[name], batch, windows, key)
        step, opt = optimiser.update(grads, state.model_opt[name], state.models[name])
        return state._replace(models={**state.models, name: optax.apply_updates(state.models[name], step)},
                              model_opt={**state.model_opt, name: opt}), loss

    def windows_of(batch: Batch, key) -> Windows:
        return choose_windows(key, batch.length, batch.obs.shape[1], a.model_window, a.model_burn_in)

    def features(state: VRMLearnerState, batch: Batch, windows: Windows, key):
        """S_t over every row, each model filtering from its burn-in's zero state, and the
        KLM's negative ELBO on the windows (a metric)."""
        prev_actions, xs = model_inputs(batch)
        size = xs.shape[:2] + (model.config.vrm_latent,)
        ds = {}
        for name, k in zip(MODELS, jax.random.split(key)):
            params = lax.stop_gradient(state.models[name])
            ds[name], _ = filter_sequence(model, params, prev_actions, xs, initial_carry(model.config, size[1:2]),
                                          jax.random.normal(k, size), windows.resets)
        klm = lax.stop_gradient(state.models["klm"])
        f_klm = model.apply(klm, xs, method=VariationalModel.features) if networks.image else None
        klm_loss, _ = elbo_terms(model, klm, ds["klm"], xs, windows.loss)
        return networks.state_features(ds["fim"].d, ds["klm"].d, xs, f_klm), klm_loss

    def update(state: VRMLearnerState, batch: Batch, key: jax.Array, progress=None, hyper=None):
        k_windows, k_features, k_sac, k_klm = jax.random.split(key, 4)
        windows = windows_of(batch, k_windows)
        s, klm_loss = features(state, batch, windows, k_features)
        sac, metrics = controller.update(state.sac, window_batch(batch, s, windows, a.model_window), k_sac,
                                         progress, hyper)
        due = state.sac.updates % a.klm_update_period == 0
        trained = due_cond(due, lambda st, b, w, k: train_model("klm", st, b, w, k)[0],
                           lambda st, b, w, k: st, state, batch, windows, k_klm)
        return trained._replace(sac=sac), {**metrics, "klm_loss": klm_loss}

    def after_warmup(state: VRMLearnerState, buffer, key: jax.Array, hyper=None) -> VRMLearnerState:
        """The FIM's updates on the warm-up's episodes; it stays frozen from then on."""
        def one(st, k):
            k_sample, k_windows, k_model = jax.random.split(k, 3)
            batch = buffer_lib.sample_episodes(buffer, k_sample, cfg.train.batch_size)
            st, loss = train_model("fim", st, batch, windows_of(batch, k_windows), k_model)
            return st, loss

        return lax.scan(one, state, jax.random.split(key, a.fim_pretrain_updates))[0]

    return Learner(init=init, update=update, after_warmup=after_warmup)
