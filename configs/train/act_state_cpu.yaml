# ACT on the low-dimensional observations (joint state + the sim's environment_state: block poses and the goal),
# sized for one CPU core: rx200-train --preset=act_state_cpu. No images: training reads a copy of the dataset
# without its videos and evaluation renders nothing (see the README's learned-policy results for the timing).
inputs: state,environment_state
policy.type: act
policy.device: cpu
policy.pretrained_backbone_weights: null
policy.push_to_hub: false
policy.chunk_size: 50                      # 1.7 s of actions at 30 fps
policy.n_action_steps: 20                  # re-plan every 0.67 s
policy.dim_model: 256
policy.dim_feedforward: 1024
policy.n_encoder_layers: 2
policy.n_vae_encoder_layers: 2
policy.optimizer_lr: 1.0e-4
batch_size: 32
steps: 6000
num_workers: 0
save_freq: 1000
log_freq: 100
wandb.enable: false
