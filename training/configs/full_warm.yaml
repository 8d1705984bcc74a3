# The full budget with a warm start (training.pretrain, docs/training.md "Warm start"): the
# slope baseline cloned into the policy by 6 DAgger rounds of 20k labelled steps, then PPO
# with a small exploration noise (log_std -3: 0.05 of the full press speed, against the slope
# baseline's 0.04 approach) and a small learning rate, the rest as full.yaml. The warm-started
# policy's validation return is in seed_<s>/pretrain.json.
BladeCut-v0:
  env_kwargs:
    fidelity: train
  max_episode_steps: 400
  n_envs: 2
  vec_env: subproc
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128], activation_fn: tanh, log_std_init: -3.0}
  n_timesteps: 200000
  seeds: [0, 1, 2]
  pretrain: {baseline: slope, steps: 20000, rounds: 6, epochs: 40}
  learning_rate: lin_3.0e-5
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
