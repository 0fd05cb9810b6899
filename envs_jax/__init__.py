"""Domains written in jnp alone (no physics engine): Minigrid-Memory and -Crossing.
"""
