"""Training: config validation, collection and evaluation, the updates, and the jitted loop
(off-policy, PPO's and DPFRL's on-policy shapes)."""
