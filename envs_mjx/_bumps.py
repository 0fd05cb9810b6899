"""The compliant-finger physics shared by Bumps-1D and Bumps-2D.

A move carries the gripper base (slide joints whose positions are prescribed: MJX does
not move a mocap body's children) and, during a push, the pushed bump (a mocap body) in
a straight line to the next cell over MOVE_SUBSTEPS MJX steps, then holds them for
SETTLE_SUBSTEPS while the finger comes to rest. Every substep the finger's hinges get a
spring-damper torque -k q - c qdot with the move's stiffness k (soft or hard) and
critical damping c, so one MJX model serves both stiffnesses. The hinge angles after the
move are what the environment discretises into the observed finger angle.

Layer: pieces.
"""
import jax
import jax.numpy as jnp
from brax.envs.base import Env
from jax import lax

from envs_mjx._mjx import load_model, make_data, mjx

MOVE_SUBSTEPS = 100
SETTLE_SUBSTEPS = 100
SOFT_STIFFNESS = 0.05  # N m / rad: rides over a bump, deflected
HARD_STIFFNESS = 5.0  # N m / rad: stays nearly straight
# About a hinge: armature 1e-4 plus a 0.01 kg rod of 0.06 m (m l^2 / 3), for the damping.
FINGER_INERTIA = 1e-4 + 0.01 * 0.06 ** 2 / 3


class BumpsEnv(Env):
    """What the Bumps domains share: their MJX model, initial data and bump heights."""

    discrete = True

    def __init__(self, asset: str):
        mj_model, self._model = load_model(asset)
        self._data0 = make_data(self._model)
        self._bump_height = jnp.asarray([mj_model.body(f"bump{i}").pos[2] for i in (1, 2)], jnp.float32)

    @property
    def backend(self) -> str:
        return "mjx"


def move(model, data, base_to: jax.Array, mocap_to: jax.Array, stiffness: jax.Array):
    """Moves the base joints (the first len(base_to) of qpos) and the mocap bodies
    linearly to `base_to` and `mocap_to` [nmocap, 3], then lets the finger settle."""
    n = base_to.shape[0]
    base_from, mocap_from = data.qpos[:n], data.mocap_pos
    velocity = (base_to - base_from) / (MOVE_SUBSTEPS * model.opt.timestep)
    damping = 2.0 * jnp.sqrt(stiffness * FINGER_INERTIA)

    def substep(i, d):
        moving = i < MOVE_SUBSTEPS
        frac = jnp.minimum((i + 1) / MOVE_SUBSTEPS, 1.0)
        hinge, hinge_vel = d.qpos[n:], d.qvel[n:]
        d = d.replace(
            qpos=jnp.concatenate([base_from + (base_to - base_from) * frac, hinge]),
            qvel=jnp.concatenate([jnp.where(moving, velocity, 0.0), hinge_vel]),
            mocap_pos=mocap_from + (mocap_to - mocap_from) * frac,
            qfrc_applied=jnp.concatenate([jnp.zeros(n), -stiffness * hinge - damping * hinge_vel]),
        )
        return mjx.step(model, d)

    return lax.fori_loop(0, MOVE_SUBSTEPS + SETTLE_SUBSTEPS, substep, data)
