# rx200-eval --policy.type=... --suite=configs/eval/quick.yaml --workers=2
# A few minutes on 2 CPU cores for the expert: the learning tasks at level 1 on held-out seeds
# (datasets for training are recorded from seed 0 up; evaluation seeds start at 100000).
name: quick
episodes: 10
seed: 100000
cells:
  - {task: click_to_grab, levels: [1, 2]}
  - {task: pick_and_sort, levels: [1]}
  - {task: pick_and_stack, levels: [1]}
