"""Algorithms as data: a name selects a loss set, a behaviour policy and the few
switches that tell them apart. The training loop never branches on the name.

  sac      recurrent SAC (SAC-discrete for discrete actions)
  cosil    SAC with the entropy bonus replaced by the imitation bonus -D (docs/method.md#cosil)
  bc       the COIL objective D(mu(s), pi(h)) on the agent's own histories; no critic
  dagger   the same loss, but the expert acts with probability beta (decaying)
  bc2sac   BC for the first p_BC of the env steps (alpha frozen), then SAC
  bc_sac   w_BC D + (1 - w_BC) L_SAC every update
  advisor  w D + (1 - w) L_SAC with w = exp(-alpha_adv D(mu, pi_IL)) from an auxiliary
           imitation-only head pi_IL (appendix eq. 8-9), off-policy on SAC
  td3      recurrent TD3 (continuous actions only)
  ppo      recurrent PPO, on-policy (cosil_jax/training/on_policy.py)
  adv_on   PPO with ADVISOR's pi_IL head and weight w (ADV-On; discrete actions only)
  dpfrl    A2C on a particle-filter belief (DPFRL; cosil_jax/training/dpfrl.py)
  vrm      SAC on two variational recurrent models (VRM; cosil_jax/training/vrm.py; continuous only)
"""
from typing import Callable, NamedTuple

import jax.numpy as jnp

from cosil_jax.algorithms.a2c import make_a2c_loss
from cosil_jax.algorithms.actor_critic import ENTROPY, IMITATION, make_actor_critic_loss
from cosil_jax.algorithms.imitation import make_imitation_loss
from cosil_jax.algorithms.ppo import make_ppo_loss
from cosil_jax.algorithms.td3 import make_td3_loss
from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets import exploration


class Algorithm(NamedTuple):
    # (networks, algo config) -> loss(trainable, targets, batch, key, progress) -> (total, metrics)
    make_loss: Callable
    # the behaviour policy while collecting (cosil_jax/nets/exploration.py)
    explore: Callable = exploration.sample
    # actor (and target) updates happen every policy_delay(cfg) updates; critics every update
    policy_delay: Callable[[AlgoConfig], int] = lambda cfg: 1
    # the actor carries an auxiliary imitation-only head pi_IL (ADVISOR)
    il_head: bool = False
    # defined for discrete action spaces; where not, False or the reason, which a ConfigError names
    discrete: bool | str = True
    # defined for continuous ones; where not, the reason, which a ConfigError names
    continuous: bool | str = True
    uses_expert: bool = True  # reads mu(s) (SAC and TD3 do not)
    critic: bool = True  # trains a critic (BC and DAgger do not)
    target_actor: bool = False  # keeps a Polyak copy of the actor (TD3's target policy)
    # the loop shape: learns from its own fresh rollouts (cosil_jax/training/on_policy.py), with a
    # state-value critic V(h), instead of from a replay buffer
    on_policy: bool = False
    # the history summary: DPFRL's particle-filter belief (cosil_jax/nets/particle_belief.py),
    # shared by policy and value, with its own on-policy loop (cosil_jax/training/dpfrl.py)
    particle_belief: bool = False
    # the history summary: VRM's two variational recurrent models (cosil_jax/nets/variational_model.py),
    # under a Markovian SAC controller, with their own learner (cosil_jax/training/vrm.py)
    variational_models: bool = False


def _actor_critic(bonus, **kwargs):
    return lambda networks, cfg: make_actor_critic_loss(networks, cfg, bonus, **kwargs)


ALGORITHMS = {
    "sac": Algorithm(_actor_critic(ENTROPY), uses_expert=False),
    "cosil": Algorithm(_actor_critic(IMITATION)),
    "bc": Algorithm(make_imitation_loss, explore=exploration.mode, critic=False),
    "dagger": Algorithm(make_imitation_loss, explore=exploration.dagger, critic=False),
    "bc2sac": Algorithm(_actor_critic(
        ENTROPY,
        # w = 1 also holds alpha still during BC (its loss is weighted by 1 - w).
        imitation_weight=lambda cfg, progress, d_il: jnp.asarray(progress < cfg.p_bc, jnp.float32),
    )),
    "bc_sac": Algorithm(_actor_critic(ENTROPY, imitation_weight=lambda cfg, progress, d_il: cfg.w_bc)),
    "advisor": Algorithm(
        _actor_critic(ENTROPY, imitation_weight=lambda cfg, progress, d_il: jnp.exp(-cfg.advisor_alpha * d_il)),
        il_head=True,
    ),
    "td3": Algorithm(make_td3_loss, explore=exploration.gaussian_noise, policy_delay=lambda cfg: cfg.policy_delay,
                     discrete=False, uses_expert=False, target_actor=True),
    "ppo": Algorithm(make_ppo_loss, uses_expert=False, on_policy=True),
    "dpfrl": Algorithm(make_a2c_loss, uses_expert=False, on_policy=True, particle_belief=True),
    "vrm": Algorithm(_actor_critic(ENTROPY), uses_expert=False, variational_models=True,
                     discrete="VRM is SAC on a tanh-Gaussian policy, defined for continuous actions only "
                              "(the paper runs it on the continuous domains)"),
    "adv_on": Algorithm(make_ppo_loss, il_head=True, on_policy=True,
                        continuous="ADV-On is defined for discrete actions only, as the official ADVISOR code "
                                   "(appendix H.2)"),
}


def get_algorithm(name: str) -> Algorithm:
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(sorted(ALGORITHMS))}")
    return ALGORITHMS[name]


