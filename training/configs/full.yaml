# Full PPO budget (issue 16's goal, at train and at default fidelity: chip rate <= 2 %, yield
# >= 0.95, a return CI above the best non-privileged baseline's; training/evaluate.py GOAL):
# 3 seeds x 200k steps on the same `train` environment as quick, then 200 test scenarios.
# `algo: recurrent_ppo` with `policy: MlpLstmPolicy` runs it with RecurrentPPO (quick_recurrent).
# 200k, not more: quick's validation return peaked by 20k steps, so 10x that per seed is
# ample for this observation; wall time on 2 cores in docs/training.md.
# PPO settings: those of quick that did best on the validation set, with larger batches;
# exploration noise log_std -2 (0.14 of the full press speed) and gamma 0.995 (a 2 s horizon),
# which stopped the plunge of log_std -0.5 and gamma 0.99 (seed 0's validation returns,
# docs/training.md "What limits it").
BladeCut-v0:
  env_kwargs:
    fidelity: train
  max_episode_steps: 400            # 4 s: the chip task wants the last mm at <= 1 mm/s (slope baseline: 2.0 s a 3-8 mm cut)
  n_envs: 2
  vec_env: subproc
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128], activation_fn: tanh, log_std_init: -2.0}
  n_timesteps: 200000
  seeds: [0, 1, 2]
  learning_rate: lin_1.0e-4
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
