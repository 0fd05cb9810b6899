"""BC and DAgger: the COIL objective (appendix eq. 10) on the agent's replayed histories.

    L(pi) = E_{(h, s) ~ D} [ D(mu(s), pi(h)) ]

with the same D as COSIL (for continuous actions the squared error of the pre-tanh mean,
or of the action with algo.divergence: squashed; cross entropy for discrete). There is
no critic and no alpha; BC and DAgger differ only in
who acts while the buffer fills (cosil_jax/nets/exploration.py).
"""
import jax

from cosil_jax.algorithms.actor_critic import (
    Targets,
    Trainable,
    masked_mean,
    previous_actions,
    transition_mask,
)
from cosil_jax.algorithms.divergence import policy_divergence
from cosil_jax.core.batch import Batch
from cosil_jax.core.config import AlgoConfig
from cosil_jax.nets.networks import Networks


def make_imitation_loss(networks: Networks, cfg: AlgoConfig):
    """Returns loss(trainable, targets, batch, key, progress) -> (total, metrics)."""

    def loss(trainable: Trainable, targets: Targets, batch: Batch, key: jax.Array, progress=0.0):
        batch_size = batch.reward.shape[1]
        out, _ = networks.actor(
            trainable.actor, previous_actions(batch.action), batch.obs, networks.initial_carry((batch_size,)),
            batch.rows,
        )
        # Every observed step t < n has a label mu(s_t), so rows 0..n-1 carry the loss.
        d = policy_divergence(networks.discrete, cfg.divergence, batch.expert_action, out)
        d = masked_mean(d[:-1], transition_mask(batch))
        return d, {"actor_loss": d, "divergence": d}

    return loss
