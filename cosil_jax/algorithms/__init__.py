"""Algorithms: each method's losses, and the registry that makes an algorithm a record of data
(a loss set, a behaviour policy, a few switches)."""
