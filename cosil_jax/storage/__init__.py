"""Storage: the episode ring buffer on device, its length buckets, and orbax checkpoints on disk."""
