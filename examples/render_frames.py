"""Render one frame of each env to PNG (the pictures in the README).

    python examples/render_frames.py [OUT_DIR]   # default docs/

Needs matplotlib (``pip install 'soc-envs[plots]'``) to write the PNG files.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib.image
import numpy as np

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.policies import catch_scripted, random_actions


def frame_after(env, policy, steps: int, seed: int) -> np.ndarray:
    """Reset with ``seed``, play ``steps`` steps of ``policy``, return the rgb frame."""
    rng = np.random.default_rng(seed)
    observations, _ = env.reset(seed=seed)
    for _ in range(steps):
        observations, *_ = env.step(policy(env, observations, rng))
    return env.render()


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for size in (24, 84):
        env = catch_v0.parallel_env(size=size, render_mode="rgb_array")
        matplotlib.image.imsave(out / f"catch_{size}.png", frame_after(env, catch_scripted, size // 2, seed=1))
    env = pac_boy_v0.parallel_env(render_mode="rgb_array")
    matplotlib.image.imsave(out / "pac_boy.png", frame_after(env, random_actions, 12, seed=4))
    print(f"wrote {sorted(p.name for p in out.glob('*.png'))} to {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs"))
