"""`cosil render`'s frames for every domain: the state expert's episode (no network to
compile), drawn by the domain's own renderer, with the panel below."""
import jax
import numpy as np
import pytest

import cosil_jax as cj
from cosil_jax.nets.networks import networks_for_env
from cosil_jax.tools import render

DOMAINS = ["car_flag", "bumps_1d", "bumps_2d", "minigrid_memory", "minigrid_crossing", "block_picking",
           "lunarlander_p"]


@pytest.mark.parametrize("domain", DOMAINS)
def test_expert_episode_frames_have_one_shape_and_change(domain):
    if domain == "block_picking":
        pytest.importorskip("pybullet")
    if domain.startswith("lunarlander"):
        pytest.importorskip("Box2D")
    cfg = cj.load_config(f"configs/{domain}/cosil.yaml")
    frames = render.episode_frames(cfg, None, jax.random.PRNGKey(3), "expert")
    assert len(frames) >= 3
    shapes = {f.shape for f in frames}
    assert len(shapes) == 1 and frames[0].ndim == 3 and frames[0].shape[2] == 3
    assert frames[0].shape[0] > render.PANEL + 100 and frames[0].dtype == np.uint8
    scene = [f[: -render.PANEL] for f in frames]
    assert np.any(scene[0] != scene[-1])  # the scene moved over the episode
    assert np.any(frames[0][-render.PANEL:] != frames[1][-render.PANEL:])  # the panel's step and numbers changed


@pytest.mark.slow
def test_policy_episode_and_animation_files(tmp_path):
    cfg = cj.load_config("configs/car_flag/cosil.yaml")
    env = cj.make_env("car_flag")
    actor = networks_for_env(cfg.network, env).init(jax.random.PRNGKey(0))["actor"]
    frames = render.episode_frames(cfg, actor, jax.random.PRNGKey(0), "policy")
    assert len(frames) == env.max_episode_steps + 1 or len(frames) >= 2
    path = render.save_animation(frames[:5], tmp_path / "a.gif")
    from PIL import Image

    with Image.open(path) as gif:
        assert gif.n_frames == 5 and gif.size == (frames[0].shape[1], frames[0].shape[0])
    with pytest.raises(ValueError, match="must end in .gif or .mp4"):
        render.save_animation(frames[:2], tmp_path / "a.png")
