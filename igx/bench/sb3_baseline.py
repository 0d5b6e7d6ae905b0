"""The reference point: Stable-Baselines3 PPO with igx's network and hyperparameters.

It trains on the Minigrid-based gymnasium env (``igx/LateExplore-v0``, ``ImpossiblyGoodEnv``)
under SB3's ``DummyVecEnv``; igx trains on its vectorised path. The network is igx's
``MinigridActorCritic`` rebuilt from SB3 parts: a features extractor with the same embeddings
and trunk, and ``net_arch`` of one 256-wide tanh layer per head before SB3's action and value
layers, so both networks have the same 236,920 parameters (checked when the model is built).
Hyperparameters are read from igx's resolved PPO configuration, so the two cannot drift apart.

Only the observation keys the learner reads are kept (``image``, ``observed_color``); the env
still computes its expert label every step, as igx's env does. Benchmark-only: SB3 is the
``bench`` extra, never a dependency of igx itself.
"""

from __future__ import annotations

import gymnasium
from gymnasium.wrappers import FilterObservation
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

import environments  # noqa: F401  (registers igx/LateExplore-v0 with gymnasium)
from igx.agents.nets import EMBED_DIM, NUM_COLOR_IDS, NUM_OBJECT_IDS, VIEW_CELLS, MinigridActorCritic
from igx.bench.instrument import SB3_SHARES, SectionTimer, instrument_sb3, profiled_windows
from igx.bench.training import paper_config
from igx.bench.timing import run_steps, timed_windows

LEARNER_KEYS = ["image", "observed_color"]


class MinigridTrunkExtractor(BaseFeaturesExtractor):
    """igx's Minigrid trunk: per-cell object + colour embeddings, the remembered colour's embedding
    added to all 9 cells, then ReLU -> 144 -> hidden -> hidden (ReLU each)."""

    def __init__(self, observation_space: gymnasium.spaces.Dict, hidden_size: int = 256):
        super().__init__(observation_space, features_dim=hidden_size)
        self.object_embedding = nn.Embedding(NUM_OBJECT_IDS, EMBED_DIM)
        self.color_embedding = nn.Embedding(NUM_COLOR_IDS, EMBED_DIM)
        self.memory_embedding = nn.Embedding(NUM_COLOR_IDS, EMBED_DIM)
        self.trunk = nn.Sequential(
            nn.ReLU(), nn.Linear(VIEW_CELLS * EMBED_DIM, hidden_size), nn.ReLU(),
            nn.Linear(hidden_size, hidden_size), nn.ReLU(),
        )

    def forward(self, obs):
        image = obs["image"].long()  # raw ids: the policy is built with normalize_images=False
        batch = image.shape[0]
        cells = self.object_embedding(image[..., 0]) + self.color_embedding(image[..., 1])
        cells = cells.reshape(batch, VIEW_CELLS, EMBED_DIM)
        # SB3 one-hot encodes Discrete observations, (B, 6) when acting and (B, 1, 6) from its buffer
        remembered = obs["observed_color"].reshape(batch, NUM_COLOR_IDS).argmax(dim=1)
        cells = cells + self.memory_embedding(remembered).unsqueeze(1)
        return self.trunk(cells.reshape(batch, VIEW_CELLS * EMBED_DIM))


def make_env(gym_id: str):
    return FilterObservation(gymnasium.make(gym_id), LEARNER_KEYS)


def build_model(env_id: str = "late_explore", seed: int = 0) -> PPO:
    """SB3 PPO with the paper's PPO hyperparameters (igx's resolved config) and igx's network."""
    config = paper_config("ppo", env_id)
    gym_id = environments.get_env_info(env_id).gym_id
    vec_env = DummyVecEnv([lambda: make_env(gym_id) for _ in range(int(config["num_envs"]))])
    hidden = int(config["hidden_size"])
    policy_kwargs = dict(
        features_extractor_class=MinigridTrunkExtractor, features_extractor_kwargs={"hidden_size": hidden},
        net_arch=dict(pi=[hidden], vf=[hidden]), activation_fn=nn.Tanh, share_features_extractor=True,
        normalize_images=False, optimizer_kwargs={"eps": float(config["adam_eps"])},
    )
    model = PPO(
        "MultiInputPolicy", vec_env, policy_kwargs=policy_kwargs, device="cpu", seed=seed, verbose=0,
        n_steps=int(config["steps_per_env"]), batch_size=int(config["minibatch_size"]),
        n_epochs=int(config["epochs"]), learning_rate=float(config["lr"]), gamma=float(config["gamma"]),
        gae_lambda=float(config["gae_lambda"]), clip_range=float(config["clip_eps"]),
        clip_range_vf=float(config["clip_eps"]),  # igx clips the value loss too
        ent_coef=float(config["entropy_coef"]), vf_coef=float(config["value_coef"]),
        max_grad_norm=float(config["max_grad_norm"]), normalize_advantage=False,
    )
    check_same_network(model, vec_env.action_space.n, hidden)
    return model


def check_same_network(model: PPO, num_actions: int, hidden: int) -> None:
    ours = sum(p.numel() for p in MinigridActorCritic(num_actions, hidden).parameters())
    theirs = sum(p.numel() for p in model.policy.parameters())
    if ours != theirs:
        raise RuntimeError(f"SB3 policy has {theirs} parameters, igx's network {ours}: not the same network")


def rollout_frames(model: PPO) -> int:
    return model.n_steps * model.n_envs


def learn_one_rollout(model: PPO) -> int:
    """One SB3 iteration (collect n_steps x n_envs, then n_epochs of minibatches); frames consumed."""
    model.learn(total_timesteps=rollout_frames(model), reset_num_timesteps=False)
    return rollout_frames(model)


def measure_sb3_training(seconds: float, repeats: int, burn_in: int) -> dict:
    """frames/s of SB3 PPO, after `burn_in` iterations (as igx's runs: see igx.bench.training)."""
    model = build_model()
    windows = timed_windows(lambda: learn_one_rollout(model), seconds, repeats,
                            warm_up=lambda: run_steps(lambda: learn_one_rollout(model), max(burn_in, 1)))
    return {"fps": windows, "frames_per_update": rollout_frames(model), "burn_in_updates": burn_in,
            "parameters": sum(p.numel() for p in model.policy.parameters())}


def profile_sb3_training(seconds: float, repeats: int, burn_in: int) -> dict:
    model = build_model()
    run_steps(lambda: learn_one_rollout(model), max(burn_in, 1))  # untimed: burn-in, or a warm-up
    timer = SectionTimer()
    instrument_sb3(timer, model)
    return profiled_windows(timer, lambda: learn_one_rollout(model), seconds, repeats, SB3_SHARES)
