"""A random rollout of Catch and of Pac-Boy, rendered to animated GIFs.

    python examples/random_rollout_gif.py                 # writes catch_random.gif, pac_boy_random.gif here
    python examples/random_rollout_gif.py --out /tmp/gifs --steps 60

Every env renders ``rgb_array`` frames (``uint8[H, W, 3]``) when built with
``render_mode="rgb_array"``; Pillow (installed with matplotlib, ``pip install
"soc-envs[plots]"``) writes them as a GIF. The frames are already drawn several screen
pixels per game cell; ``--scale`` enlarges them further (nearest-neighbour).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image

from soc_envs import catch_v0, pac_boy_v0


def rollout_frames(env, steps: int, seed: int) -> list[np.ndarray]:
    """Frames of up to ``steps`` steps of uniformly random actions; a new episode starts when one ends."""
    for agent in env.possible_agents:
        env.action_space(agent).seed(seed)  # the spaces' own generators draw the random actions
    env.reset(seed=seed)
    frames = [env.render()]
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step({agent: env.action_space(agent).sample() for agent in env.agents})
        frames.append(env.render())
    return frames


def write_gif(frames: list[np.ndarray], path: Path, scale: int, fps: int) -> None:
    """Write ``frames`` (uint8[H, W, 3]) as a looping GIF, each pixel ``scale`` x ``scale``."""
    images = [Image.fromarray(np.kron(f, np.ones((scale, scale, 1), dtype=np.uint8))) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("."))
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scale", type=int, default=1, help="enlarge each frame this many times")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    envs = {
        "catch_random.gif": catch_v0.parallel_env(size=24, render_mode="rgb_array"),
        "pac_boy_random.gif": pac_boy_v0.parallel_env(render_mode="rgb_array"),
    }
    for name, env in envs.items():
        frames = rollout_frames(env, args.steps, args.seed)
        write_gif(frames, args.out / name, args.scale, env.metadata["render_fps"])
        print(f"wrote {args.out / name}: {len(frames)} frames of {frames[0].shape}")


if __name__ == "__main__":
    main()
