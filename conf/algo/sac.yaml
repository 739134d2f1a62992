# SAC with a V network, fixed temperature (mammrl.agents.sac.SACConfig)
name: sac
beta: 0.2
gamma: 0.98
tau: 0.005
lr: 3.0e-4
grad_clip: null
