!!python/object/apply:collections.OrderedDict
- - - ent_coef
    - 0.0
  - - n_envs
    - 8
  - - n_timesteps
    - 500000.0
  - - policy
    - MlpPolicy
