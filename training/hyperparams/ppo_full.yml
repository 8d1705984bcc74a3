# Generated from training/configs/full.yaml by `python -m training.zoo`; do not edit
# (tests/test_zoo.py compares it with the configuration). rl-baselines3-zoo:
#   python -m rl_zoo3.train --algo ppo --env BladeCut-v0 --gym-packages envs --conf-file <this file>
BladeCut-v0:
  env_kwargs:
    fidelity: train
    max_episode_steps: 400
  n_envs: 2
  n_timesteps: 200000
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  policy: MlpPolicy
  policy_kwargs: dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-2.0)
  learning_rate: lin_1.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.1
  normalize_advantage: true
  ent_coef: 0.001
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  sde_sample_freq: -1
