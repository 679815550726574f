# rl-zoo3 hyper-parameters for DQN, keyed by env id. Generated from the TOML recipes by
# `python -m linefollow_agents.zoo` (do not edit by hand: tests hold this file to the recipes).
# Train: python -m rl_zoo3.train --algo dqn --env ENV_ID --gym-packages linefollow_env \
#            --conf-file agents/hyperparams/rl_zoo3/dqn.yml --seed 0 --num-threads 1
# What rl-zoo3 cannot express (the route seed sequence, the batched vector env, the evaluation):
# see the docstring of linefollow_agents.zoo (agents/zoo.py).
# from agents/hyperparams/dqn_manoeuvre5.toml
LineFollowManoeuvre5-v0:
  n_envs: 16
  n_timesteps: 3000000
  policy: MlpPolicy
  n_steps: 8
  learning_rate: 0.00025
  buffer_size: 500000
  learning_starts: 20000
  batch_size: 256
  gamma: 0.97
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 2000
  exploration_fraction: 0.2
  exploration_final_eps: 0.02
  policy_kwargs: dict(net_arch=[128, 128])
  env_kwargs:
    route: random
    action_mode: manoeuvre5
    observation_mode: reading
    episode:
      lateral_weight: 200.0
      heading_weight: 1.0
      off_route_penalty: 50.0
      progress_weight: 0.2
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
  - linefollow_agents.zoo.LateralAbsShaping:
      weight: 50.0
  - linefollow_agents.zoo.Features:
      previous: true
      last_action: true
  monitor_kwargs: dict(info_keywords=('is_success',))

# from agents/hyperparams/dqn_manoeuvre3.toml
LineFollowManoeuvre3-v0:
  n_envs: 16
  n_timesteps: 1500000
  policy: MlpPolicy
  learning_rate: 0.00025
  buffer_size: 500000
  learning_starts: 20000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  target_update_interval: 4000
  exploration_fraction: 0.2
  exploration_final_eps: 0.02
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
  - linefollow_agents.zoo.LateralAbsShaping:
      weight: 10.0
  - linefollow_agents.zoo.ActionRepeat:
      repeat: 3
  - linefollow_agents.zoo.Features:
      stack: 4
      previous: true
      age: true
      last_action: true
      wheel_speeds: true
  monitor_kwargs: dict(info_keywords=('is_success',))

# from agents/hyperparams/dqn_manoeuvre5_reading.toml
LineFollow-v0:
  n_envs: 16
  n_timesteps: 600000
  policy: MlpPolicy
  learning_rate: 0.00025
  buffer_size: 500000
  learning_starts: 20000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  target_update_interval: 4000
  exploration_fraction: 0.2
  exploration_final_eps: 0.02
  policy_kwargs: dict(net_arch=[64, 64])
  env_kwargs:
    route: random
    action_mode: manoeuvre5
    observation_mode: reading
    episode:
      lateral_weight: 200.0
      heading_weight: 1.0
      off_route_penalty: 50.0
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
  - linefollow_agents.zoo.LateralAbsShaping:
      weight: 10.0
  - linefollow_agents.zoo.ActionRepeat:
      repeat: 2
  - linefollow_agents.zoo.Features: {}
  monitor_kwargs: dict(info_keywords=('is_success',))
