# SAC with a V network (mammrl.agents.sac.SACConfig)
name: sac
beta: 0.2                 # entropy temperature: the paper's fixed value, or the start when learned
target_entropy: null      # null: beta stays fixed (the paper); a number: nats per action dimension
gamma: 0.98
tau: 0.005
lr: 3.0e-4
grad_clip: null
