"""Improve the hop-level policy of ``HopperPinHop-v0`` with the cross-entropy method.

The policy sets the hopping controller's parameters for each hop from the apex state,
linearly in two features, the hip's forward speed's error to the commanded speed and the
hip's height off the configuration's apex height:

    action = clip(b + W @ [xdot_apex - target_speed, z_apex - apex_height], -1, 1)

with b (k values) and W (k x 2), k = 3 (desired speed, foot-placement gain, decompression
stiffness; see ``hopperpin.envs.hop.PARAMETER_RANGES``). The zero policy is the paper's
controller with its fixed parameters, where the search starts. Each iteration draws a
population of policies from a Gaussian, runs each for one episode (all at once, on the
vector environment: one compiled batch), keeps the best fifth and refits the Gaussian to
them. Numpy only; the learning curve is plotted with matplotlib.

    python examples/cem_hop_policy.py                      # ~1 min on 2 cores
    python examples/cem_hop_policy.py --iterations 3 --population 6 --hops 4 --out /tmp/cem
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def features(obs: np.ndarray, target_speed: float, apex_height: float, chain: object) -> np.ndarray:
    """(N, 2): the apex's hip forward speed error [m/s] and hip height error [m]."""
    out = np.empty((len(obs), 2))
    for i, row in enumerate(obs):
        q = [0.0, *row[:5]]  # x is left out of the observation; the hip's x does not matter
        s = chain.evaluate(q, row[5:11].tolist())
        out[i] = (s.hip_velocity[0] - target_speed, q[1] + s.leg[1] - apex_height)
    return out


def evaluate(envs, thetas: np.ndarray, seed: int, target_speed: float, apex_height: float):
    """One episode of each policy (rows of thetas, one per sub-environment): the returns."""
    from hopperpin.robot.chain import Chain

    chain = Chain(envs.unwrapped.core.hopper)
    n, k = len(thetas), envs.single_action_space.shape[0]
    b, gain = thetas[:, :k], thetas[:, k:].reshape(n, k, 2)
    obs, _ = envs.reset(seed=seed)
    returns = np.zeros(n)
    running = np.ones(n, dtype=bool)
    while running.any():
        f = features(obs, target_speed, apex_height, chain)
        actions = np.clip(b + np.einsum("nkj,nj->nk", gain, f), -1.0, 1.0)
        obs, reward, terminated, truncated, _ = envs.step(actions)
        returns += np.where(running, reward, 0.0)
        running &= ~(terminated | truncated)
    return returns


def main(argv: list[str] | None = None) -> int:
    """Run the search, write the learning curve (PNG and JSON); the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--hops", type=int, default=15, help="hops per episode")
    parser.add_argument("--target-speed", type=float, default=1.3, help="commanded speed [m/s]")
    parser.add_argument("--sigma", type=float, default=0.3, help="initial spread, action units")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/cem"))
    args = parser.parse_args(argv)

    import gymnasium as gym

    import hopperpin.envs  # noqa: F401  (registers the environments)
    from hopperpin.run.scenarios import get_scenario

    cfg = get_scenario("paper")
    envs = gym.make_vec(
        "HopperPinHop-v0",
        num_envs=args.population,
        max_episode_steps=args.hops,
        target_speed=args.target_speed,
    )
    k = envs.single_action_space.shape[0]
    dim = k + 2 * k
    rng = np.random.default_rng(args.seed)
    mean, std = np.zeros(dim), np.full(dim, args.sigma)
    elite = max(2, args.population // 5)
    height = cfg.controller.apex_height
    paper = float(
        evaluate(envs, np.zeros((args.population, dim)), args.seed, args.target_speed, height)[0]
    )
    curve = {"iteration": [], "mean": [], "best": [], "elite_mean": [], "policy_mean": []}
    best_theta, best_return = mean.copy(), paper
    for it in range(args.iterations):
        thetas = mean + std * rng.standard_normal((args.population, dim))
        returns = evaluate(envs, thetas, args.seed, args.target_speed, height)
        order = np.argsort(returns)[::-1][:elite]
        mean, std = thetas[order].mean(axis=0), thetas[order].std(axis=0) + 0.02
        if returns[order[0]] > best_return:
            best_return, best_theta = float(returns[order[0]]), thetas[order[0]].copy()
        at_mean = float(
            evaluate(
                envs, np.tile(mean, (args.population, 1)), args.seed, args.target_speed, height
            )[0]
        )
        for key, value in (
            ("iteration", it + 1),
            ("mean", float(returns.mean())),
            ("best", float(returns[order[0]])),
            ("elite_mean", float(returns[order].mean())),
            ("policy_mean", at_mean),
        ):
            curve[key].append(value)
        print(
            f"iteration {it + 1}: population mean {returns.mean():.3f}, best "
            f"{returns[order[0]]:.3f}, policy at the mean {at_mean:.3f} (paper {paper:.3f})",
            flush=True,
        )
    envs.close()

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    args.out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(6.0, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x = curve["iteration"]
    ax.plot(x, curve["policy_mean"], "o-", label="policy at the mean")
    ax.plot(x, curve["elite_mean"], "s--", label="elite mean")
    ax.plot(x, curve["mean"], ":", label="population mean")
    ax.axhline(paper, color="k", linewidth=1.0, label="paper's fixed parameters")
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"return over {args.hops} hops")
    ax.set_title(f"CEM on HopperPinHop-v0, commanded speed {args.target_speed:g} m/s")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "cem_learning_curve.png", dpi=120)
    summary = {
        "paper_return": paper,
        "best_return": best_return,
        "best_policy": best_theta.tolist(),
        "curve": curve,
        "settings": {k: str(v) for k, v in vars(args).items()},
    }
    (args.out / "cem_learning_curve.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"wrote {args.out / 'cem_learning_curve.png'}; best return {best_return:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
