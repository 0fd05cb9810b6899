"""docs/figures/block_picking_expert.png: one expert episode of Block-Picking, the
height maps the agent observes (top) beside an RGB view of the scene from the side
(bottom), every step until the movable block is lifted.

    python scripts/block_picking_figure.py [--seed 4] [--out docs/figures/block_picking_expert.png]
"""
import argparse

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from envs_py import block_picking as bp  # noqa: E402
from envs_py import block_picking_sim as sim  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--out", default="docs/figures/block_picking_expert.png")
    args = parser.parse_args()
    scene, mu = sim.BlockPickingSim(), jax.jit(bp.expert_action)
    obs, _ = scene.reset(seed=args.seed)
    frames, reward, actions = [(obs, scene.side_view())], 0.0, []
    while reward == 0.0 and len(frames) <= sim.MAX_EPISODE_STEPS:
        action = np.asarray(mu(obs[-sim.STATE_SIZE:]))
        obs, reward, *_ = scene.step(action)
        frames.append((obs, scene.side_view()))
        actions.append(action)
    movable = int(obs[-1])
    fig, axes = plt.subplots(2, len(frames), figsize=(1.6 * len(frames), 4.0))
    for t, (o, rgb) in enumerate(frames):
        heights = o[: sim.IMAGE * sim.IMAGE].reshape(sim.IMAGE, sim.IMAGE)
        axes[0, t].imshow(heights, cmap="viridis", vmin=0, vmax=sim.MAX_HEIGHT)
        holding, last = o[sim.IMAGE * sim.IMAGE], o[sim.IMAGE * sim.IMAGE + 1]
        axes[0, t].set_title(f"t={t} hold={holding:.0f} r={last:.0f}", fontsize=7)
        axes[1, t].imshow(rgb)
        if t:
            g = (actions[t - 1][0] + 1) / 2
            axes[1, t].set_title(f"g={g:.1f} dz={0.05 * actions[t - 1][3]:+.2f}", fontsize=7)
    for ax in axes.ravel():
        ax.set_xticks([]), ax.set_yticks([])
    fig.suptitle(f"Block-Picking, expert, seed {args.seed}: height maps (top, 0-0.2 m) and the scene; "
                 f"block {movable} is the movable one", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    scene.close()
    print(f"wrote {args.out}: {len(frames) - 1} steps, reward {reward}")


if __name__ == "__main__":
    main()
