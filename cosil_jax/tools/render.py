"""Rendered episodes: what a trained policy (or the state expert) does, as an animation.

An episode is played in JAX, deterministically (the policy's mode, as evaluation plays
it), and its states are drawn afterwards, one frame per step, each with a panel below:
the step, the reward, the action taken, the expert's action, and the observation the
policy saw (its numbers, or a picture of an image observation). How a domain is drawn:
- MJX domains (Car-Flag, Bumps): MuJoCo's offscreen renderer on the domain's model, with
  a floor, a light and, for Car-Flag, the flags and the blue zone added for the picture
  (their colours from the episode's green side); qpos and the bumps' positions come from
  the episode's MJX states. The GL backend is EGL unless MUJOCO_GL says otherwise.
- Minigrid: the grid drawn from the state (walls grey, key and ball green, goal green,
  the agent a red triangle pointing its way).
- Host domains (Block-Picking, LunarLander): the episode is replayed on a fresh host
  instance, reset with the same seed and stepped with the same actions (the domains are
  deterministic), which renders itself: pybullet's TinyRenderer from the side, or
  gymnasium's rgb_array.
"""
import os
from importlib import resources
from pathlib import Path
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from cosil_jax.algorithms.registry import get_algorithm
from cosil_jax.core.config import Config
from cosil_jax.envs.bridge import SEED_RANGE
from cosil_jax.nets.exploration import policy_mode
from cosil_jax.training import rollout
from cosil_jax.training.train import env_for, networks_for

FRAME = 240  # pixels: the scene's height (and width, for square scenes)
PANEL = 56  # pixels of text and observation below the scene


def make_play(env, networks):
    """play(actor_params, key) -> (the reset key, the stacked env states s_0..s_T, the
    actions a_0..a_{T-1}, the number of steps T) of one deterministic episode;
    actor_params None plays the expert. Compiled once per kind (policy or expert)."""
    steps = env.max_episode_steps

    def run(params, key):
        state = env.reset(key)
        actor = rollout.initial_actor_state(networks, 1)

        def step(carry, k):
            state, actor, alive = carry
            if params is None:
                action = state.info["expert_action"]
            else:
                batched = jax.tree.map(lambda x: x[None], state)
                action, actor = rollout.policy_step(networks, params, actor, batched.obs,
                                                    lambda out: policy_mode(networks, out), k)
                action = action[0]
            nxt = env.step(state, action)
            return (nxt, actor, alive * (1.0 - nxt.done)), (nxt, action, alive)

        # The step keys are the noise of a stochastic belief (DPFRL's); other policies ignore them.
        keys = jax.random.split(jax.random.fold_in(key, 1), steps)
        _, (states, actions, alive) = jax.lax.scan(step, (state, actor, jnp.ones(())), keys)
        return state, states, actions, alive

    run = jax.jit(run)

    def play(actor_params, key):
        first, states, actions, alive = run(actor_params, key)
        length = int(np.sum(np.asarray(alive)))  # steps taken while the episode ran
        states = jax.tree.map(lambda a, b: np.concatenate([np.asarray(a)[None], np.asarray(b)[:length]]), first, states)
        return key, states, np.asarray(actions)[:length], length

    return play


def _at(tree, t):
    return jax.tree.map(lambda x: x[t], tree)


# -- scenes -------------------------------------------------------------------------------


def _mujoco():
    from envs_mjx._mjx import mujoco  # imported there, with its GL backend chosen

    return mujoco


def _mujoco_scene(asset: str, extra: Callable = lambda spec: None):
    mujoco = _mujoco()
    spec = mujoco.MjSpec.from_file(os.fspath(resources.files("envs_mjx") / "assets" / asset))
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7])
    floor = spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.85, 0.85, 0.8, 1])
    floor.contype = floor.conaffinity = 0
    extra(spec)
    model = spec.compile()
    model.vis.headlight.ambient[:] = [0.4, 0.4, 0.4]
    try:
        renderer = mujoco.Renderer(model, FRAME, FRAME if asset != "car_flag.xml" else 2 * FRAME)
    except Exception as error:  # no GL context: name the backend and the way out
        raise RuntimeError(
            f"MuJoCo's offscreen renderer could not start with MUJOCO_GL={os.environ.get('MUJOCO_GL')} "
            f"({error}); rendering needs EGL (libEGL, e.g. Mesa's) or OSMesa: set MUJOCO_GL=egl or osmesa") from None
    return mujoco, model, renderer


def _mujoco_frames(asset, states, camera, extra=lambda spec: None, colour=None):
    mujoco, model, renderer = _mujoco_scene(asset, extra)
    if colour is not None:
        colour(model, states)
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = camera
    frames = []
    for t in range(len(states.obs)):
        data.qpos[:] = states.pipeline_state.qpos[t]
        if model.nmocap:
            data.mocap_pos[:] = states.pipeline_state.mocap_pos[t]
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        frames.append(renderer.render().copy())
    renderer.close()
    return frames


def _car_flag_frames(env, env_cfg, states, key, actions):
    mujoco = _mujoco()
    from envs_mjx import car_flag

    def flags(spec):
        for name, x in (("flag_plus", car_flag.FLAG_POSITION), ("flag_minus", -car_flag.FLAG_POSITION)):
            spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.03, 0.12, 0],
                                    pos=[x, 0, 0.12], contype=0, conaffinity=0)
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[car_flag.ZONE_HALF_WIDTH, 0.08, 0.005],
                                pos=[car_flag.ZONE_CENTER, 0, 0.005], rgba=[0.2, 0.4, 1.0, 0.6], contype=0, conaffinity=0)

    def colour(model, states):
        green_plus = float(states.info["side"][0]) > 0
        green, red = [0.1, 0.8, 0.1, 1], [0.9, 0.1, 0.1, 1]
        model.geom("flag_plus").rgba[:] = green if green_plus else red
        model.geom("flag_minus").rgba[:] = red if green_plus else green

    return _mujoco_frames("car_flag.xml", states, ([0, 0, 0.05], 1.5, 90, -12), flags, colour)


def _bumps_frames(env, env_cfg, states, key, actions):
    if env.state_size == 7:  # Bumps-2D: a 4x4 grid of 0.06 m cells
        return _mujoco_frames("bumps_2d.xml", states, ([0.09, 0.09, 0.02], 0.45, 120, -40))
    return _mujoco_frames("bumps_1d.xml", states, ([0.35, 0, 0.04], 0.6, 90, -10))


_GRID_COLOURS = {1: (0, 0, 0), 2: (110, 110, 110), 5: (30, 200, 60), 6: (30, 200, 60), 8: (30, 200, 60)}


def _grid_image(kinds: np.ndarray, cell: int, pose=None) -> np.ndarray:
    """A [x, y] grid of minigrid object types as an RGB picture, y down; keys and balls
    marked by shape, the agent (x, y, dir) as a triangle."""
    from PIL import Image, ImageDraw

    width, height = kinds.shape
    image = Image.new("RGB", (width * cell, height * cell), (40, 40, 40))
    draw = ImageDraw.Draw(image)
    for x in range(width):
        for y in range(height):
            box = [x * cell, y * cell, (x + 1) * cell - 1, (y + 1) * cell - 1]
            kind = int(kinds[x, y])
            if kind == 0:
                continue  # unseen
            draw.rectangle(box, fill=_GRID_COLOURS.get(kind, (0, 0, 0)) if kind in (1, 2, 8) else (0, 0, 0))
            if kind == 5:  # key: a bar
                draw.rectangle([box[0] + cell // 3, box[1] + 2, box[2] - cell // 3, box[3] - 2], fill=_GRID_COLOURS[5])
            elif kind == 6:  # ball
                draw.ellipse([box[0] + 2, box[1] + 2, box[2] - 2, box[3] - 2], fill=_GRID_COLOURS[6])
    if pose is not None:
        x, y, direction = (int(v) for v in pose)
        cx, cy, r = (x + 0.5) * cell, (y + 0.5) * cell, cell * 0.4
        tip = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]][direction], float)
        side = np.array([-tip[1], tip[0]])
        points = [(cx + r * tip[0], cy + r * tip[1]), (cx - r * tip[0] + r * side[0], cy - r * tip[1] + r * side[1]),
                  (cx - r * tip[0] - r * side[0], cy - r * tip[1] - r * side[1])]
        draw.polygon(points, fill=(220, 40, 40))
    return np.asarray(image)


def _grid_frames(env, env_cfg, states, key, actions):
    world = states.pipeline_state
    cell = FRAME // world.grid.shape[1]
    return [_grid_image(world.grid[t], cell, (*world.pos[t], world.dir[t])) for t in range(len(states.obs))]


def _host_seed(key) -> int:
    """The seed HostEnv.reset drew from this key (cosil_jax/envs/bridge.py)."""
    return int(jax.random.randint(key, (), 0, SEED_RANGE))


def _block_picking_frames(env, env_cfg, states, key, actions):
    from envs_py.block_picking_sim import BlockPickingSim

    scene = BlockPickingSim(**{k: v for k, v in env_cfg.kwargs.items() if k == "movable"})
    scene.reset(seed=_host_seed(key))
    frames = [scene.side_view(FRAME)]
    for action in actions:
        scene.step(action)
        frames.append(scene.side_view(FRAME))
    scene.close()
    return frames


def _lunar_lander_frames(env, env_cfg, states, key, actions):
    import gymnasium as gym

    lander = gym.make("LunarLander-v3", continuous=True, render_mode="rgb_array")
    lander.reset(seed=_host_seed(key))
    frames = [lander.render()]
    for action in actions:
        lander.step(np.asarray(action))
        frames.append(lander.render())
    lander.close()
    return frames


SCENES = {"car_flag": _car_flag_frames, "bumps_1d": _bumps_frames, "bumps_2d": _bumps_frames,
          "minigrid_memory": _grid_frames, "minigrid_crossing": _grid_frames,
          "block_picking": _block_picking_frames, "lunarlander": _lunar_lander_frames,
          "lunarlander_p": _lunar_lander_frames, "lunarlander_v": _lunar_lander_frames}


# -- panels and files ---------------------------------------------------------------------


def _numbers(x) -> str:
    x = np.atleast_1d(np.asarray(x, np.float64))
    return "[" + ", ".join(f"{v:+.2f}" for v in x[:8]) + (", ..." if x.size > 8 else "") + "]"


def _observation_picture(obs: np.ndarray, height: int) -> Optional[np.ndarray]:
    """An image observation drawn small (a minigrid view, a height map); None for vectors."""
    from cosil_jax.nets.encoders import DEPTH_IMAGE, MINIGRID_VIEW

    if obs.size == int(np.prod(MINIGRID_VIEW)):
        return _grid_image(obs.reshape(MINIGRID_VIEW)[..., 0], height // MINIGRID_VIEW[0])
    if obs.size == DEPTH_IMAGE * DEPTH_IMAGE + 2:
        depth = obs[: DEPTH_IMAGE * DEPTH_IMAGE].reshape(DEPTH_IMAGE, DEPTH_IMAGE).astype(np.uint8)
        from PIL import Image

        return np.asarray(Image.fromarray(depth).resize((height, height)).convert("RGB"))
    return None


def with_panel(frame: np.ndarray, lines: list, picture: Optional[np.ndarray]) -> np.ndarray:
    from PIL import Image, ImageDraw

    frame = np.asarray(frame, np.uint8)[..., :3]
    width = max(frame.shape[1], 320)
    canvas = Image.new("RGB", (width, frame.shape[0] + PANEL), (255, 255, 255))
    canvas.paste(Image.fromarray(frame), (0, 0))
    draw = ImageDraw.Draw(canvas)
    left = 4
    if picture is not None:
        canvas.paste(Image.fromarray(picture), (4, frame.shape[0] + 2))
        left = picture.shape[1] + 10
    for i, line in enumerate(lines):
        draw.text((left, frame.shape[0] + 3 + 13 * i), line, fill=(0, 0, 0))
    return np.asarray(canvas)


class EpisodeRenderer:
    """renderer(actor_params, key, label) -> the frames of one deterministic episode of
    cfg's env, each with its panel (actor_params None: the expert). The env and the
    compiled episode are made once for all episodes; close() ends a host env."""

    def __init__(self, cfg: Config):
        self._draw = SCENES.get(cfg.env.name)
        if self._draw is None:
            raise ValueError(f"no renderer for {cfg.env.name!r}; renderable: {', '.join(sorted(SCENES))}")
        self._cfg = cfg
        algorithm = get_algorithm(cfg.algo.name)
        self._env = env_for(cfg, algorithm)
        self._play = make_play(self._env, networks_for(cfg, self._env, algorithm))

    def __call__(self, actor_params: Optional[dict], key: jax.Array, label: str) -> list:
        reset_key, states, actions, length = self._play(actor_params, key)
        return _with_panels(self._draw(self._env, self._cfg.env, states, reset_key, actions),
                            states, actions, length, label)

    def close(self) -> None:
        if rollout.is_host_env(self._env):
            self._env.base.close()


def episode_frames(cfg: Config, actor_params: Optional[dict], key: jax.Array, label: str) -> list:
    """The frames of one deterministic episode, each with its panel."""
    renderer = EpisodeRenderer(cfg)
    try:
        return renderer(actor_params, key, label)
    finally:
        renderer.close()


def _with_panels(frames, states, actions, length: int, label: str) -> list:
    out, total = [], 0.0
    for t, frame in enumerate(frames):
        obs = np.asarray(states.obs[t])
        reward = float(states.reward[t]) if t else 0.0
        total += reward
        lines = [f"{label}  step {t}/{length}  reward {reward:+.2f}  return {total:+.2f}"]
        if t < length:
            lines.append(f"action {_numbers(actions[t])}  expert {_numbers(states.info['expert_action'][t])}")
        picture = _observation_picture(obs, PANEL - 4)
        lines.append("observation (left)" if picture is not None else f"observation {_numbers(obs)}")
        out.append(with_panel(frame, lines, picture))
    return out


def side_by_side(left: list, right: list) -> list:
    """Two episodes' frames next to each other; the shorter one holds its last frame."""
    steps = max(len(left), len(right))
    pad = lambda frames: frames + [frames[-1]] * (steps - len(frames))  # noqa: E731
    height = max(left[0].shape[0], right[0].shape[0])
    fit = lambda f: np.pad(f, ((0, height - f.shape[0]), (0, 0), (0, 0)), constant_values=255)  # noqa: E731
    return [np.concatenate([fit(a), np.full((height, 8, 3), 255, np.uint8), fit(b)], axis=1)
            for a, b in zip(pad(left), pad(right))]


def save_animation(frames: list, path: Path, fps: int = 8, scale: float = 1.0) -> Path:
    """A .gif (Pillow; 64 colours, small files) or .mp4 (imageio with ffmpeg) of the
    frames, resized by `scale`."""
    from PIL import Image

    path = Path(path)
    if scale != 1.0:
        frames = [np.asarray(Image.fromarray(f).resize((max(1, int(f.shape[1] * scale)), max(1, int(f.shape[0] * scale))),
                                                       Image.LANCZOS)) for f in frames]
    size = max(f.shape[0] for f in frames), max(f.shape[1] for f in frames)
    frames = [np.pad(f, ((0, size[0] - f.shape[0]), (0, size[1] - f.shape[1]), (0, 0)), constant_values=255)
              for f in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        images = [Image.fromarray(f).quantize(64, method=Image.Quantize.MEDIANCUT) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    elif path.suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise RuntimeError("writing .mp4 needs imageio with ffmpeg: pip install imageio imageio-ffmpeg; "
                               "or write a .gif") from None
        imageio.mimsave(path, frames, fps=fps)
    else:
        raise ValueError(f"--out must end in .gif or .mp4, got {path.name!r}")
    return path
