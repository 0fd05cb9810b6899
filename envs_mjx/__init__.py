"""MuJoCo domains of cosil-jax as MJX environments with the Brax `Env` protocol.
"""
from envs_mjx import _mjx  # noqa: F401  (imports mujoco quietly before Brax does)
