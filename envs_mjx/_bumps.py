"""The compliant-finger physics shared by Bumps-1D and Bumps-2D.

A move carries the gripper base (slide joints whose positions are prescribed: MJX does
not move a mocap body's children) and, during a push, the pushed bump (a mocap body) in
a straight line to the next cell over MOVE_SUBSTEPS MJX steps, then holds them for
SETTLE_SUBSTEPS while the finger comes to rest. Every substep the finger's hinges get a
spring-damper (stiffness k of the move, soft or hard, critical damping c), set in the
model per move and integrated linearly implicitly, so one MJX model serves both. The hinge
angles after the move are what the environment discretises into the observed finger
angle. Only the finger's tip sphere collides (sphere-box is the cheap MJX pair), and one
Newton iteration solves the single contact: 30 MJX steps per move, 7x fewer than the
first version's 200 at 2 ms, and the same MDP (scripts/bumps_same_mdp.py).
"""
import jax
import jax.numpy as jnp
from brax.envs.base import Env
from jax import lax

from envs_mjx._mjx import load_model, make_data, mjx

# A move: 20 steps of the model's 5 ms (a cell in 2.5-3 mm steps, fine enough for the tip
# to be pushed sideways onto a bump's top rather than straight up into it), then 10 steps
# of 10 ms (solref's 20 ms time constant allows no coarser) in which the soft finger,
# released on a free cell, decays to under 0.03 rad. 30 MJX steps in all.
MOVE_SUBSTEPS = 20
SETTLE_SUBSTEPS = 10
SETTLE_TIMESTEP = 0.01
SOFT_STIFFNESS = 0.1  # N m / rad: rides over a bump, deflected; settles in 0.1 s when free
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
    linearly to `base_to` and `mocap_to` [nmocap, 3] over MOVE_SUBSTEPS steps of the
    model's timestep, then lets the finger settle for SETTLE_SUBSTEPS steps of
    SETTLE_TIMESTEP (nothing but the finger moves then, so coarser steps suffice)."""
    n = base_to.shape[0]
    base_from, mocap_from = data.qpos[:n], data.mocap_pos
    velocity = (base_to - base_from) / (MOVE_SUBSTEPS * model.opt.timestep)
    damping = 2.0 * jnp.sqrt(stiffness * FINGER_INERTIA)

    def spring(model):
        # The hinge springs as MuJoCo joint stiffness k (explicit) and damping c + dt k,
        # which MuJoCo's Euler step integrates implicitly: a linearly implicit spring-
        # damper, stable at any dt (the hard spring's omega of 211 rad/s would need
        # dt < 2 / omega explicitly), with the exact static torque k q against a contact.
        hinges = jnp.arange(model.njnt) >= n
        return model.replace(jnt_stiffness=jnp.where(hinges, stiffness, 0.0),
                             dof_damping=jnp.where(hinges, damping + model.opt.timestep * stiffness, 0.0))

    def substep(model, frac, base_velocity, d):
        d = d.replace(
            qpos=jnp.concatenate([base_from + (base_to - base_from) * frac, d.qpos[n:]]),
            qvel=jnp.concatenate([base_velocity, d.qvel[n:]]),
            mocap_pos=mocap_from + (mocap_to - mocap_from) * frac,
        )
        return mjx.step(model, d)

    move_model = spring(model)
    settle_model = spring(model.replace(opt=model.opt.replace(timestep=jnp.float32(SETTLE_TIMESTEP))))
    data = lax.fori_loop(0, MOVE_SUBSTEPS,
                         lambda i, d: substep(move_model, (i + 1) / MOVE_SUBSTEPS, velocity, d), data)
    return lax.fori_loop(0, SETTLE_SUBSTEPS, lambda i, d: substep(settle_model, 1.0, jnp.zeros(n), d), data)
