# A small Diffusion Policy for a CPU (76M parameters, ~1 s / step at batch 2, 0.6 s per action chunk):
# rx200-train --preset=diffusion_cpu.
policy.type: diffusion
policy.device: cpu
policy.pretrained_backbone_weights: null
policy.push_to_hub: false
policy.horizon: 16
policy.n_action_steps: 8
policy.drop_n_last_frames: 7
policy.down_dims: "[256,512,1024]"
policy.noise_scheduler_type: DDIM
policy.num_inference_steps: 10
batch_size: 4
steps: 3000
num_workers: 0
save_freq: 1000
log_freq: 100
trackio.enable: false
