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
policy.down_dims: "[64,128,256]"           # 5M parameters: 0.1-0.2 s per step on one core
policy.noise_scheduler_type: DDIM
policy.num_inference_steps: 10
batch_size: 32
steps: 8000
num_workers: 0
save_freq: 2000
log_freq: 100
trackio.enable: false
