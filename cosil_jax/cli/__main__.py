"""`python -m cosil_jax.cli`: the same as the `cosil` command."""
import sys

from cosil_jax.cli import main

sys.exit(main())
