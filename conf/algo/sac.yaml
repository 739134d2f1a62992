# SAC with a V network (mammrl.agents.sac.SACConfig)
name: sac
beta: 0.2                 # entropy temperature: the paper's fixed value, or the start when learned
target_entropy: -1.0      # beta is learned to hold -1 nat per action dimension; null: fixed (the paper)
gamma: 0.98
tau: 0.005
lr: 3.0e-4
grad_clip: null
