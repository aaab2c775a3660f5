# ACT on the low-dimensional observations (joint state + environment_state: the perceived object state and goal),
# sized for one CPU core: rx200-train --preset=act_state_cpu. No images: training reads a copy of the dataset
# without its videos and evaluation renders nothing (timings: benchmarks/results/learning_cpu/README.md).
inputs: state,environment_state
policy.type: act
policy.device: cpu
policy.pretrained_backbone_weights: null
policy.push_to_hub: false
policy.chunk_size: 30                      # 1 s of actions at 30 fps
policy.n_action_steps: 10                  # re-plan every 0.33 s
policy.dim_model: 128                      # dim 256 + the VAE cost 15x more per step on this CPU
policy.dim_feedforward: 512
policy.n_encoder_layers: 2
policy.use_vae: false                      # the expert is deterministic: one mode per state
policy.optimizer_lr: 1.0e-4
batch_size: 32
steps: 12000
num_workers: 0
save_freq: 2000
log_freq: 100
trackio.enable: false
