# TD3 with HER (mammrl.agents.td3.TD3Config)
name: td3
gamma: 0.98
tau: 0.005
lr: 3.0e-4
policy_delay: 2
policy_noise: 0.2
noise_clip: 0.5
exploration_noise: 0.2
grad_clip: null
