"""Training and evaluation: ``train(cfg)`` and the pieces it is made of."""

from torchhand.training.agents import make_agent
from torchhand.training.algo_config import CriticSettings, CrossQConfig, PPOConfig, SACConfig, TQCConfig, algo_config
from torchhand.training.checkpoint import check_compatible, load_checkpoint, save_checkpoint
from torchhand.training.envs import EnvSettings, env_settings
from torchhand.training.evaluate import evaluate_checkpoint, evaluate_policy, evaluate_run
from torchhand.training.logging import LoggerSettings, logger_settings
from torchhand.training.policy import load_policy
from torchhand.training.representation import FMSettings, fm_settings
from torchhand.training.run_settings import CollectorSettings, RunSettings, run_settings
from torchhand.training.train import train

__all__ = ["CollectorSettings", "CriticSettings", "CrossQConfig", "EnvSettings", "FMSettings", "LoggerSettings",
           "PPOConfig", "RunSettings", "SACConfig", "TQCConfig", "algo_config", "check_compatible", "env_settings",
           "evaluate_checkpoint", "evaluate_policy", "evaluate_run", "fm_settings", "load_checkpoint", "load_policy",
           "logger_settings", "make_agent", "run_settings", "save_checkpoint", "train"]
