# Quick PPO run for the README's main job (`make run`): trains in about 4 minutes on 2
# cores, leaving time for the evaluation on the 100-scenario test set (measured wall times:
# docs/training.md). rl-baselines3-zoo style: the hyperparameters of one environment under its
# id (every key: training/config.py).
BladeCut-v0:
  env_kwargs:
    fidelity: train                 # rows graded toward the bone, gradual front release: the approach signal of `accurate` (docs/cutting.md 6a)
  max_episode_steps: 150            # 1.5 s: a full-speed 8 mm cut and withdrawal take 1 s
  n_envs: 2
  vec_env: subproc
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -0.5}
  n_timesteps: 50000
  seeds: [0]
  learning_rate: 1.0e-4
  n_steps: 512
  batch_size: 128
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  validation: {freq: 6250, scenarios: 10}
  checkpoint_freq: 12500
  test: {scenarios: 100, workers: 2}
  torch_threads: 1
