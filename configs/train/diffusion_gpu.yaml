# Diffusion Policy at LeRobot's own size for one GPU: rx200-train --preset=diffusion_gpu.
policy.type: diffusion
policy.device: cuda
policy.pretrained_backbone_weights: null
policy.push_to_hub: false
policy.use_amp: true
policy.noise_scheduler_type: DDIM
policy.num_inference_steps: 10
batch_size: 64
steps: 50000
num_workers: 4
save_freq: 10000
log_freq: 200
trackio.enable: false
