"""Hyper-parameter grids for `cosil sweep`: parsing --grid, the points, their names.

    cosil sweep configs/car_flag/cosil.yaml --grid algo.Dbar=0,0.5,1.0 --grid algo.actor_lr=1e-3,3e-4 --seeds 4

A grid is the Cartesian product of the listed values (here 3 x 2 points), each point run
over the same seeds. Every (point, seed) is one run of one vmapped program (the values
are traced inputs, cosil_jax/core/hyper.py), so the grid compiles once. Each point gets the
directory <out>/<name> (name "Dbar=0.5,actor_lr=0.0003"), laid out as a `cosil train`
run directory, so that `cosil eval` and `cosil render` work on it.
"""
import itertools

from cosil_jax.core.config import ConfigError
from cosil_jax.core.hyper import check_traceable


def parse_grid(texts) -> dict:
    """['algo.Dbar=0,0.5'] -> {'algo.Dbar': [0.0, 0.5]}, checked: traceable keys, each
    named once, with at least one number each."""
    grid = {}
    for text in texts:
        key, raw = _split(text)
        check_traceable([key])
        if key in grid:
            raise ConfigError(f"--grid {key} is given twice; list all its values in one --grid {key}=v1,v2,...")
        values = []
        for item in raw.split(","):
            try:  # float(), not YAML: YAML 1.1 reads 1e-3 as a string
                values.append(float(item))
            except ValueError:
                raise ConfigError(f"--grid {key}: {item.strip()!r} is not a number") from None
        if len(set(values)) != len(values):
            raise ConfigError(f"--grid {key}: a value is listed twice ({raw})")
        grid[key] = values
    if not grid:
        raise ConfigError("cosil sweep needs at least one --grid KEY=v1,v2,..., e.g. --grid algo.Dbar=0,0.5,1.0")
    return grid


def _split(text: str) -> tuple:
    if "=" not in text or not text.split("=", 1)[1].strip():
        raise ConfigError(f"--grid {text!r} must look like KEY=v1,v2,..., e.g. algo.Dbar=0,0.5,1.0")
    key, raw = text.split("=", 1)
    return key.strip(), raw


def points(grid: dict) -> list:
    """The grid's points in order (the last key varies fastest), each {dotted key: value}."""
    keys = list(grid)
    return [dict(zip(keys, values)) for values in itertools.product(*grid.values())]


def point_name(point: dict) -> str:
    """{'algo.Dbar': 0.5, 'algo.actor_lr': 0.0003} -> 'Dbar=0.5,actor_lr=0.0003'."""
    return ",".join(f"{key.split('.', 1)[1]}={value:.10g}" for key, value in point.items())
