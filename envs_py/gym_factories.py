"""Factories of gymnasium environments for the worker processes of envs_py/pool.py.

They live apart from the cosil-jax env classes so that a spawned worker, which imports
the factory's module to unpickle it, loads gymnasium alone and not JAX.
"""
LUNAR_LANDER_STEPS = 160  # SPEC 5


def lunar_lander():
    import gymnasium as gym

    return gym.make("LunarLander-v3", continuous=True, max_episode_steps=LUNAR_LANDER_STEPS)
