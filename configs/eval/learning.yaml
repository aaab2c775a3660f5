# rx200-eval --policy.type=lerobot --policy.path=CKPT --suite=configs/eval/learning.yaml --workers=2
# The learned-policy benchmark (benchmarks/results/learning_cpu): 50 seeds not used for training, on the two learning tasks.
name: learning
episodes: 50
seed: 100000
cells:
  - {task: click_to_grab, levels: [1]}
  - {task: pick_and_sort, levels: [1]}
