"""Block-Picking (docs/method.md#block-picking): two blocks look alike and only one can be lifted; the agent
must try one and feel whether it moves. pybullet on the host (envs_py/block_picking_sim.py)
through the bridge (cosil_jax/envs/bridge.py), in this process or in worker processes.

The agent observes the 84x84 height map, quantised to uint8 (HEIGHT_STEP = 0.2 m / 255,
under 1 mm per level), followed by the holding flag and the last reward (0 or 1): 7058
bytes per step in the buffer. The image encoder (network.obs_encoder: nature_cnn)
broadcasts the two flags into the 84x84x3 tensor of the paper. The privileged state is
the gripper's fingertip position and openness, the holding flag, both blocks' positions
and which block is movable (block_picking_sim.STATE_FIELDS); the expert reads it.

Expert (waypoints from the state, in jnp): open and go to HOVER_Z (down from the start
at 0.2 m) while centring over the movable block, descend to GRASP_Z, close, then lift
while holding.
"""
import functools

import jax.numpy as jnp

from cosil_jax.envs.adapters import PartiallyObserved
from cosil_jax.envs.bridge import HostEnv
from envs_py import block_picking_sim as sim
from envs_py.block_picking_sim import BlockPickingSim

HEIGHT_STEP = sim.MAX_HEIGHT / 255.0
HOVER_Z, GRASP_Z = 0.12, 0.015  # fingertip heights: above the blocks; around a block's lower half
ALIGNED = 0.005  # metres: close enough in x and y to descend


def _image_and_flags(base_obs):
    heights = jnp.round(base_obs[..., : sim.IMAGE * sim.IMAGE] / HEIGHT_STEP)
    flags = base_obs[..., sim.IMAGE * sim.IMAGE: sim.IMAGE * sim.IMAGE + 2]
    return jnp.concatenate([heights, flags], axis=-1).astype(jnp.uint8)


def _state(base_obs):
    return base_obs[..., -sim.STATE_SIZE:]


def expert_action(state):
    """mu(s) in [-1, 1]^4: (2 g - 1, dx / 0.05, dy / 0.05, dz / 0.05)."""
    tip, holding = state[0:3], state[4] > 0.5
    block = jnp.where(state[11] > 0.5, state[8:11], state[5:8])
    to_block = block[:2] - tip[:2]
    aligned = jnp.all(jnp.abs(to_block) < ALIGNED)
    move_xy = jnp.clip(to_block / sim.STEP_METRES, -1.0, 1.0)
    height = jnp.where(aligned, GRASP_Z, HOVER_Z)
    move_z = jnp.clip((height - tip[2]) / sim.STEP_METRES, -1.0, 1.0)
    at_block = aligned & (tip[2] <= GRASP_Z + ALIGNED)
    approach = jnp.concatenate([jnp.ones(1), move_xy, move_z[None]])
    close = jnp.array([-1.0, 0.0, 0.0, 0.0])
    lift = jnp.array([-1.0, 0.0, 0.0, 1.0])
    return jnp.where(holding, lift, jnp.where(at_block, close, approach))


def _picked(base_state):
    return (base_state.reward > 0).astype(jnp.float32)


class BlockPicking(PartiallyObserved):
    """Args:
      movable: "random" (which block moves is drawn from the episode's seed: the same
        seed gives the same episode) or "alternate" (it alternates at every reset of an
        instance, as the reference).
      num_workers: worker processes stepping the pybullet instances (0: this process).
    """

    observation_size = sim.IMAGE * sim.IMAGE + 2
    state_size = sim.STATE_SIZE
    action_size = 4
    discrete = False
    max_episode_steps = sim.MAX_EPISODE_STEPS
    observation_dtype = jnp.uint8

    def __init__(self, movable: str = "random", num_workers: int = 0):
        BlockPickingSim.check_movable(movable)
        base = HostEnv(functools.partial(BlockPickingSim, movable), sim.OBS_SIZE, 4, sim.MAX_EPISODE_STEPS,
                       num_workers=num_workers)
        super().__init__(base, observe=_image_and_flags, expert=expert_action,
                         max_episode_steps=sim.MAX_EPISODE_STEPS, success=_picked, privileged=_state)
