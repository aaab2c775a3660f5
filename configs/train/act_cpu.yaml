# ACT sized for a 2-4 core CPU: rx200-train --preset=act_cpu (the default for --policy.type=act without a GPU).
# Flags of stock lerobot-train; anything given on the command line wins.
policy.type: act
policy.device: cpu
policy.pretrained_backbone_weights: null   # offline: no ImageNet download (the ResNet-18 trains from scratch)
policy.push_to_hub: false
policy.chunk_size: 50                      # 1.7 s of actions at 30 fps
policy.n_action_steps: 50
policy.dim_model: 256
policy.dim_feedforward: 1024
policy.n_encoder_layers: 2
policy.n_vae_encoder_layers: 2
policy.optimizer_lr: 1.0e-4
policy.optimizer_lr_backbone: 1.0e-4
batch_size: 8
steps: 4000
num_workers: 0
save_freq: 1000
log_freq: 100
trackio.enable: false
