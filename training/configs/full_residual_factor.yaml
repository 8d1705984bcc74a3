# The full budget as a residual policy whose press action is a speed factor on the slope
# baseline's (training.residual, form multiplicative; docs/training.md "Residual policy"):
# a = a_base exp(r), r in [-1, 1], so the policy presses up to e times faster or slower than
# the baseline, and its exploration noise is relative to the baseline's speed. Relative noise
# of 0.1-0.5 in log speed keeps the baseline's yield (0.91-0.94 against 0.92 without noise),
# where 0.03 of the full press speed added takes it to 0.87
# (benchmarks/study_exploration_noise.py). Exploration noise log_std -1.2 (0.3 in log speed);
# the slice action is left at the baseline's (scale 0); learning rate 2e-4 (1e-4 learned the
# closer stop but not the speed: docs/training.md "A speed-factor residual"); the rest as
# full_residual.yaml.
BladeCut-v0:
  env_kwargs:
    fidelity: train
  max_episode_steps: 400
  n_envs: 2
  vec_env: subproc
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128], activation_fn: tanh, log_std_init: -1.2}
  n_timesteps: 200000
  seeds: [0, 1, 2]
  residual: {baseline: slope, scale: [1.0, 0.0], form: multiplicative}
  learning_rate: 2.0e-4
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
