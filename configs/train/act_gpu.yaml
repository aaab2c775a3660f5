# ACT at LeRobot's own size for one GPU: rx200-train --preset=act_gpu (the default for act when CUDA is there).
policy.type: act
policy.device: cuda
policy.pretrained_backbone_weights: null   # offline; set ResNet18_Weights.IMAGENET1K_V1 where the hub is reachable
policy.push_to_hub: false
policy.use_amp: true
batch_size: 32
steps: 30000
num_workers: 4
save_freq: 5000
log_freq: 200
trackio.enable: false
