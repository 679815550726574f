# rl-zoo3 hyper-parameters for PPO, keyed by env id. Generated from the TOML recipes by
# `python -m linefollow_agents.zoo` (do not edit by hand: tests hold this file to the recipes).
# Train: python -m rl_zoo3.train --algo ppo --env ENV_ID --gym-packages linefollow_env \
#            --conf-file agents/hyperparams/rl_zoo3/ppo.yml --seed 0 --num-threads 1
# What rl-zoo3 cannot express (the route seed sequence, the batched vector env, the evaluation):
# see the docstring of linefollow_agents.zoo (agents/zoo.py).
# from agents/hyperparams/ppo_pwm.toml
LineFollowPWM-v0:
  n_envs: 16
  n_timesteps: 4000000
  policy: MlpPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)
  env_kwargs:
    route: random
    action_mode: pwm
    observation_mode: reading+speeds
    episode:
      lateral_weight: 200.0
      heading_weight: 1.0
      off_route_penalty: 50.0
      progress_cap: 1.0
      speed_tracking_weight: 1.0
    randomize:
      start_heading_rad: 0.95
      start_lateral_m: 0.05
      motor_gain_spread: 0.05
    route_config:
      corner_probability: 0.6
      corner_angle_deg:
      - 60.0
      - 90.0
  env_wrapper:
  - linefollow_agents.zoo.Features:
      stack: 4
      previous: true
      age: true
      last_action: true
      wheel_speeds: true
  monitor_kwargs: dict(info_keywords=('is_success',))

# from agents/hyperparams/ppo_manoeuvre5.toml
LineFollowManoeuvre5-v0:
  n_envs: 16
  n_timesteps: 4000000
  policy: MlpPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(net_arch=[64, 64])
  env_kwargs:
    route: random
    action_mode: manoeuvre5
    observation_mode: reading+speeds
    episode:
      lateral_weight: 200.0
      heading_weight: 1.0
      off_route_penalty: 50.0
    randomize:
      start_heading_rad: 0.95
      start_lateral_m: 0.05
      motor_gain_spread: 0.05
    route_config:
      corner_probability: 0.4
      corner_angle_deg:
      - 45.0
      - 90.0
  env_wrapper:
  - linefollow_agents.zoo.Features:
      stack: 4
      previous: true
      age: true
      last_action: true
      wheel_speeds: true
  monitor_kwargs: dict(info_keywords=('is_success',))

# from agents/hyperparams/ppo_manoeuvre3.toml
LineFollowManoeuvre3-v0:
  n_envs: 16
  n_timesteps: 4000000
  policy: MlpPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: dict(net_arch=[64, 64])
  env_kwargs:
    route: random
    action_mode: manoeuvre3
    observation_mode: reading+speeds
    episode:
      lateral_weight: 200.0
      heading_weight: 1.0
      off_route_penalty: 50.0
    randomize:
      start_heading_rad: 0.95
      start_lateral_m: 0.05
      motor_gain_spread: 0.05
    route_config:
      corner_probability: 0.4
      corner_angle_deg:
      - 45.0
      - 90.0
  env_wrapper:
  - linefollow_agents.zoo.Features:
      stack: 4
      previous: true
      age: true
      last_action: true
      wheel_speeds: true
  monitor_kwargs: dict(info_keywords=('is_success',))
