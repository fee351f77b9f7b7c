"""Your own training loop under the paper's protocol: tabular Q-learning on flat Catch 24, via the harness."""

import argparse

import numpy as np

from baselines.bench.harness import Harness
from soc_envs.envs.flat import CatchFlatEnv

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--out", default="results/catch24-quick")
parser.add_argument("--budget", default="quick")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()


def state(obs):  # (ball column - paddle column, ball row), read off the 24 x 24 screen
    ball = np.argwhere(obs[0, :-1])
    paddle = int(np.flatnonzero(obs[0, -1])[0])
    row, col = ball[0] if len(ball) else (23, paddle)
    return col - paddle + 23, row


rng, q = np.random.default_rng(args.seed), np.zeros((47, 24, 3))
env = CatchFlatEnv(size=24)
obs, _ = env.reset(seed=args.seed)
harness = Harness("catch24", args.out, "my_q", args.seed, CatchFlatEnv(size=24), args.budget, "tabular Q, 30 lines")
for epoch in harness.epochs():
    for _ in range(epoch.train_steps):  # the loop stays yours: epsilon-greedy Q-learning, lr 0.5
        s = state(obs)
        a = int(rng.integers(3)) if rng.random() < 0.1 else int(q[s].argmax())
        obs, reward, terminated, truncated, _ = env.step(a)
        q[s][a] += 0.5 * (reward + (0.0 if terminated else 0.99 * q[state(obs)].max()) - q[s][a])
        obs = env.reset()[0] if terminated or truncated else obs
    result = epoch.evaluate(lambda o: int(q[state(o)].argmax()))  # greedy: the suite's evaluation policy
    print(f"epoch {epoch.index:3d}  score {result.score:+.2f}")
harness.finish()
print(f"results: {harness.out}/results.csv (soc-bench report / compare read it like any run)")
