# Friction-aware ABS policy on what the car has: the estimated friction with
# its sigma and validity, the speed observer and the car's sensors, trained over the plant
# population (tuning seeds, training tires). PPO on the batched ABS-v0. See train/policy.py.
name: abs_ppo_estimated
env:
  id: tirenet/ABS-v0
  friction_info: estimated     # RealtimeEstimator inside the batched kernel (as ABS-v0 estimated)
  speed_signal: observer       # tirenet's speed observer: no true speed in the loop
  sensors: car                 # CAN wheel-speed frames, pressure-sensor noise
  estimator_change_points: 20  # as the ABS bench (tirenet.bench.abs_eval.ENV_DEFAULTS)
  action: abs_pressure_mu_v1   # pressure range scaled with the estimated mu (obs[6])
  n_envs: 32
  max_time_s: 60.0             # a low-friction plant on ice from 140 km/h needs ~50 s
  lock_penalty: 0.5
  # plant population: K sub-batches of n_envs/K cars, each driving one plant
  # plant_for_seed(s, tires="train") of a tuning seed s (never a report seed; the held-out
  # tires never drawn); one sub-batch re-drawn every redraw_every_steps vector steps
  plants:
    seeds: tuning
    tires: train
    sub_batches: 8
    redraw_every_steps: 1000   # a plant lives 8000 vector steps (80 s; the longest stop ~50 s)
  # domain randomisation: ranges are [lo, hi] or lists of [lo, hi] (drawn by length);
  # mass_kg is a known loading (the estimator is told it); the plant's mass factor is not
  train:
    surfaces: [dry_asphalt, wet_asphalt, gravel, packed_snow, ice]
    jump_prob: 0.35
    surfaces_after: [dry_asphalt, wet_asphalt, gravel, packed_snow, ice]
    v0_kmh: [40, 140]                      # covers the bench's 60, 100 and 130 km/h
    mass_kg: [[1250, 1450], [1550, 1800]]  # 1450-1550 kg held out (the benchmark's 1500)
    jump_at_m: [[4, 12], [18, 40]]         # 12-18 m held out (the benchmark's 15)
  # periodic evaluation (nominal plant, estimated friction): every surface and jump at the
  # held-out mass and jump distance; the report figures are the ABS bench's (report plants)
  heldout:
    surfaces: [dry_asphalt, wet_asphalt, gravel, packed_snow, ice]
    jumps: [[dry_asphalt, packed_snow], [packed_snow, dry_asphalt], [wet_asphalt, ice], [ice, wet_asphalt]]
    v0_kmh: [60, 130]
    mass_kg: [1500]
    jump_at_m: 15.0
algo:
  ppo:
    total_timesteps: 20000000     # guard with --time-limit-min 30
    policy: MlpPolicy
    normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
    hyperparams:
      n_steps: 256
      batch_size: 1024
      n_epochs: 5
      learning_rate: 0.0003
      gamma: 0.99
      gae_lambda: 0.95
      clip_range: 0.2
      ent_coef: 0.0
      vf_coef: 0.5
      max_grad_norm: 0.5
    policy_kwargs:
      net_arch: {pi: [64, 64], vf: [64, 64]}
      activation_fn: tanh
      log_std_init: -1.0
reward:
  kind: decel
  lock_coef: 0.1
eval:
  freq: 500000          # env steps between periodic evaluations
torch_threads: 1
