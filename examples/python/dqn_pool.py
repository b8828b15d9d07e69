"""A complete DQN agent in plain PyTorch, CleanRL style, on a pool of generated mazes with the
agent-centred view, evaluated on held-out mazes beside a random policy.

    pip install . torch          # mazerl from the repository root, and PyTorch
    python examples/python/dqn_pool.py --steps 200000

It trains on `--train` mazes (pool seed 0) with a new maze every episode and random starts, then
runs the greedy policy once from the start of each of `--test` held-out mazes (pool seed 1) and
prints the success rate and the mean ratio of the path taken to the shortest path, with a uniformly
random policy's figures on the same mazes beside them (and the policy with 5% random actions, which
breaks the loops a reactive policy falls into). `--obs sensors` gives the network mazerl's
`sensors` features (walls around, position, offset to the goal) instead of the view.

One file, no framework: the vector env is a `mazerl.VectorEnv` (a `gymnasium.vector.VectorEnv`), the
replay buffer is numpy, the network a three-layer MLP, the loss Huber on the TD error of a target
network copied every `--target-every` steps; next-step auto-reset, so the step that follows an
episode's end is not a transition and is not stored.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn

import mazerl


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--train", type=int, default=1000, help="training mazes (pool seed 0)")
    p.add_argument("--test", type=int, default=100, help="held-out mazes (pool seed 1)")
    p.add_argument("--size", default="21x11", help="maze size WIDTHxHEIGHT (odd sides)")
    p.add_argument("--braid", type=float, default=None, help="generator: share of dead ends opened")
    p.add_argument("--wall-density", type=float, default=None, help="generator: target wall density")
    p.add_argument("--obs", default="view", choices=["view", "sensors"])
    p.add_argument("--view-size", type=int, default=7)
    p.add_argument("--envs", type=int, default=32)
    p.add_argument("--steps", type=int, default=200_000, help="environment steps in all")
    p.add_argument("--max-episode-steps", type=int, default=200)
    p.add_argument("--buffer", type=int, default=100_000)
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--gamma", type=float, default=0.97)
    p.add_argument("--hidden", type=int, default=128)
    p.add_argument("--learn-start", type=int, default=5_000)
    p.add_argument("--train-every", type=int, default=1, help="vector steps between gradient steps")
    p.add_argument("--target-every", type=int, default=1_000, help="gradient steps between target copies")
    p.add_argument("--eps-start", type=float, default=1.0)
    p.add_argument("--eps-end", type=float, default=0.05)
    p.add_argument("--eps-fraction", type=float, default=0.5, help="share of --steps over which epsilon falls")
    p.add_argument("--reward-step", type=float, default=-0.01)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    return p.parse_args()


class QNet(nn.Module):
    def __init__(self, n_in: int, hidden: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, 4))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.flatten(1).float())


def evaluate(mazes: list, policy, args: argparse.Namespace, seed: int) -> tuple[float, float]:
    """One episode from the start of each maze: success rate, and the mean of path length / shortest
    path over the successes."""
    n = len(mazes)
    env = mazerl.VectorEnv(mazes, num_envs=n, obs=args.obs, max_episode_steps=args.max_episode_steps,
                           backend="cpu", **({"view_size": args.view_size} if args.obs == "view" else {}))
    obs, _ = env.reset(seed=seed)
    done = np.zeros(n, bool)
    success = np.zeros(n, bool)
    length = np.zeros(n, int)
    rng = np.random.default_rng(seed)
    for t in range(1, args.max_episode_steps + 1):
        obs, _, term, trunc, _ = env.step(policy(obs, rng))
        newly = (term | trunc) & ~done
        success |= term & ~done
        length[newly] = t
        done |= newly
        if done.all():
            break
    shortest = np.array([len(m.shortest_path()) - 1 for m in mazes])
    ratio = float(np.mean(length[success] / shortest[success])) if success.any() else float("nan")
    return float(success.mean()), ratio


def main() -> None:
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    w, h = (int(x) for x in args.size.lower().split("x"))
    gen = dict(braid=args.braid, wall_density=args.wall_density)
    train = mazerl.MazePool.generate(args.train, w, h, seed=0, **gen)
    test = mazerl.MazePool.generate(args.test, w, h, seed=1, **gen)
    seen = {m.to_text() for m in train}
    held_out = [m for m in test if m.to_text() not in seen]
    view = {"view_size": args.view_size} if args.obs == "view" else {}
    env = mazerl.VectorEnv(train, num_envs=args.envs, obs=args.obs, random_start=True,
                           max_episode_steps=args.max_episode_steps, reward_step=args.reward_step,
                           backend="cpu", **view)
    obs_shape = env.single_observation_space.shape
    n_in = int(np.prod(obs_shape))
    q, target = QNet(n_in, args.hidden), QNet(n_in, args.hidden)
    target.load_state_dict(q.state_dict())
    opt = torch.optim.Adam(q.parameters(), lr=args.lr)

    dtype = env.single_observation_space.dtype
    buf_obs = np.zeros((args.buffer, *obs_shape), dtype)
    buf_next = np.zeros_like(buf_obs)
    buf_act = np.zeros(args.buffer, np.int64)
    buf_rew = np.zeros(args.buffer, np.float32)
    buf_term = np.zeros(args.buffer, np.float32)
    stored, head = 0, 0

    rng = np.random.default_rng(args.seed)
    obs, _ = env.reset(seed=args.seed)
    resetting = np.zeros(args.envs, bool)  # the next step of these envs is a reset step, no transition
    updates, t0, returns, episodes, goals = 0, time.time(), [], 0, 0
    vector_steps = args.steps // args.envs
    for step in range(vector_steps):
        frac = min(1.0, step * args.envs / (args.eps_fraction * args.steps))
        eps = args.eps_start + frac * (args.eps_end - args.eps_start)
        with torch.no_grad():
            greedy = q(torch.as_tensor(obs)).argmax(1).numpy()
        actions = np.where(rng.random(args.envs) < eps, rng.integers(0, 4, args.envs), greedy)
        next_obs, rew, term, trunc, _ = env.step(actions)
        keep = ~resetting
        k = int(keep.sum())
        idx = (head + np.arange(k)) % args.buffer
        buf_obs[idx], buf_next[idx] = obs[keep], next_obs[keep]
        buf_act[idx], buf_rew[idx], buf_term[idx] = actions[keep], rew[keep], term[keep]
        head, stored = (head + k) % args.buffer, min(args.buffer, stored + k)
        episodes += int((term | trunc).sum())
        goals += int(term.sum())
        resetting = term | trunc
        obs = next_obs

        if stored >= args.learn_start and step % args.train_every == 0:
            j = rng.integers(0, stored, args.batch)
            o, o2 = torch.as_tensor(buf_obs[j]), torch.as_tensor(buf_next[j])
            with torch.no_grad():
                y = torch.as_tensor(buf_rew[j]) + args.gamma * target(o2).max(1).values * (1 - torch.as_tensor(buf_term[j]))
            pred = q(o).gather(1, torch.as_tensor(buf_act[j])[:, None]).squeeze(1)
            loss = nn.functional.smooth_l1_loss(pred, y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            updates += 1
            if updates % args.target_every == 0:
                target.load_state_dict(q.state_dict())
        if (step + 1) % max(1, vector_steps // 10) == 0:
            sps = (step + 1) * args.envs / (time.time() - t0)
            print(f"step {(step + 1) * args.envs:>9}  eps {eps:.2f}  episodes {episodes:>6}  "
                  f"goal rate {goals / max(1, episodes):.2f}  {sps:,.0f} env-steps/s", flush=True)

    def greedy_policy(o, _rng):
        with torch.no_grad():
            return q(torch.as_tensor(o)).argmax(1).numpy()

    def random_policy(o, r):
        return r.integers(0, 4, len(o))

    def eps_policy(o, r):
        # A reactive policy that sees only its surroundings can loop forever between two cells;
        # a 5% random action (as Atari DQN evaluations use) breaks the loops.
        return np.where(r.random(len(o)) < 0.05, r.integers(0, 4, len(o)), greedy_policy(o, r))

    shortest = np.mean([len(m.shortest_path()) - 1 for m in held_out])
    print(f"\n{len(held_out)} held-out {args.size} mazes (pool seed 1, not in the {args.train} training mazes; "
          f"{gen}; mean shortest path {shortest:.1f}), one episode each from the start, at most "
          f"{args.max_episode_steps} steps; obs {args.obs}")
    for name, policy in [("DQN (greedy)", greedy_policy), ("DQN (eps 0.05)", eps_policy),
                         ("random", random_policy)]:
        rate, ratio = evaluate(held_out, policy, args, seed=7)
        print(f"  {name:<14} success {rate:.2f}   path / shortest {ratio:.2f}")
    rate, ratio = evaluate(list(train)[: len(held_out)], eps_policy, args, seed=7)
    print(f"  {'DQN (eps 0.05) on train':<13} success {rate:.2f}   path / shortest {ratio:.2f}   "
          f"(first {len(held_out)} training mazes)")


if __name__ == "__main__":
    main()
