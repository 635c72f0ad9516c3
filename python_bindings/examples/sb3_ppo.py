"""PPO (stable-baselines3) on both gfsclik environments, with a small budget.

- ``GfsClik-v0``: each step proposes a whole genetic fuzzy system (a normalized 62-gene
  genome) and is scored by one closed-loop episode; the best J seen is kept.
- ``GfsClikSchedule-v0``: the policy schedules the K_p / K_d multipliers every 50 ms; the
  J of every finished episode is ``info["fitness"]`` on its last step.

Both print the best J found next to plain CLIK's J on the same scenario (lower is better).

    python examples/sb3_ppo.py                      # both envs, default budget (~1-2 min)
    python examples/sb3_ppo.py --env schedule --timesteps 20000 --seed 3
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

import gfsclik  # noqa: F401  (registers the environments)


class BestFitness(BaseCallback):
    """Keeps the lowest ``info["fitness"]`` (J) of the episodes finished during training."""

    def __init__(self) -> None:
        super().__init__()
        self.best = math.inf
        self.episodes = 0

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "fitness" in info:
                self.episodes += 1
                self.best = min(self.best, info["fitness"])
        return True


def plain_clik_fitness(scenario: str) -> float:
    """J of plain CLIK (hand-tuned gains): the neutral genome, i.e. the zero action."""
    env = gym.make("GfsClik-v0", scenario=scenario)
    env.reset(seed=0)
    return env.step(np.zeros(62, np.float32))[4]["fitness"]


def train(env_name: str, timesteps: int, seed: int, scenario: str) -> None:
    if env_name == "genome":
        env = gym.make("GfsClik-v0", scenario=scenario)
        model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, seed=seed, device="cpu")
    else:
        # Normalized actions: a = 0 is plain CLIK, which is where PPO's policy starts.
        env = gym.make(
            "GfsClikSchedule-v0", scenario=scenario, decision_interval=50, normalize_actions=True
        )
        model = PPO(
            "MlpPolicy", env, n_steps=512, batch_size=128, gamma=0.999, seed=seed, device="cpu"
        )
    callback = BestFitness()
    start = time.perf_counter()
    model.learn(timesteps, callback=callback)
    elapsed = time.perf_counter() - start
    # The trained policy, deterministically, on the same scenario.
    obs, _ = env.reset(seed=seed)
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    final = info["fitness"]
    clik = plain_clik_fitness(scenario)
    print(
        f"{env.spec.id:>20} ({scenario}): {timesteps} steps, {callback.episodes} episodes in "
        f"{elapsed:.1f} s | best J during training {callback.best:.6g} | trained policy "
        f"J {final:.6g} | plain CLIK J {clik:.6g}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", choices=["genome", "schedule", "both"], default="both")
    parser.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="PPO steps per env (default 2048 for genome, 12288 for schedule)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", default="train", help="train, test, mc:<i> or random")
    args = parser.parse_args()
    if args.timesteps is not None and args.timesteps <= 0:
        parser.error(f"--timesteps must be positive, got {args.timesteps}")
    import torch

    torch.set_num_threads(1)
    for env_name, default in (("genome", 2048), ("schedule", 12288)):
        if args.env in (env_name, "both"):
            train(env_name, args.timesteps or default, args.seed, args.scenario)


if __name__ == "__main__":
    main()
