"""Factories of gymnasium environments for the worker processes of envs_py/pool.py.

They live apart from the cosil-jax env classes so that a spawned worker, which imports
the factory's module to unpickle it, loads gymnasium alone and not JAX.
"""
LUNAR_LANDER_STEPS = 160  # docs/method.md#lunarlander-p-and-lunarlander-v


def lunar_lander(max_episode_steps: int = LUNAR_LANDER_STEPS):
    """Gymnasium's continuous LunarLander; other step limits serve scripts/lunarlander_landers.py."""
    import gymnasium as gym

    return gym.make("LunarLander-v3", continuous=True, max_episode_steps=max_episode_steps)
