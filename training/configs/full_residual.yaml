# The full budget as a residual policy (training.residual, docs/training.md "Residual
# policy"): the policy's press action is a correction added to the slope baseline's (the
# composed controller starts exactly at the baseline), its slice action is left at the
# baseline's (scale 0: exploration noise in the slicing speed changes the pressing force the
# baseline reads, benchmarks/study_exploration_noise.py). Exploration noise log_std -3.5
# (0.03 of the full press speed: the sampled episodes keep the baseline's behaviour, yield
# 0.87 against 0.92 deterministic); the rest as full.yaml.
BladeCut-v0:
  env_kwargs:
    fidelity: train
  max_episode_steps: 400
  n_envs: 2
  vec_env: subproc
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128], activation_fn: tanh, log_std_init: -3.5}
  n_timesteps: 200000
  seeds: [0, 1, 2]
  residual: {baseline: slope, scale: [1.0, 0.0]}
  learning_rate: 1.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.001
  validation: {freq: 25000, scenarios: 24}
  checkpoint_freq: 25000
  test: {scenarios: 200, workers: 2}
  torch_threads: 1
