# Generated from training/configs/quick.yaml by `python -m training.zoo`; do not edit
# (tests/test_zoo.py compares it with the configuration). rl-baselines3-zoo:
#   python -m rl_zoo3.train --algo ppo --env BladeCut-v0 --gym-packages envs --conf-file <this file>
BladeCut-v0:
  env_kwargs:
    fidelity: train
    max_episode_steps: 150
  n_envs: 2
  n_timesteps: 50000
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  policy: MlpPolicy
  policy_kwargs: dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-0.5)
  learning_rate: 0.0001
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  normalize_advantage: true
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  sde_sample_freq: -1
