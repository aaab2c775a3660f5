# A small Diffusion Policy on the low-dimensional observations (joint state + environment_state), for one CPU
# core: rx200-train --preset=diffusion_state_cpu. No images, no video decoding.
inputs: state,environment_state
policy.type: diffusion
policy.device: cpu
policy.pretrained_backbone_weights: null
policy.push_to_hub: false
policy.horizon: 16
policy.n_action_steps: 8
policy.drop_n_last_frames: 7
policy.down_dims: "[128,256,512]"
policy.noise_scheduler_type: DDIM
policy.num_inference_steps: 10
batch_size: 32
steps: 6000
num_workers: 0
save_freq: 1000
log_freq: 100
wandb.enable: false
