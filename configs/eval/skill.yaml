# rx200-eval --policy.type=skill --suite=configs/eval/skill.yaml --workers=2   (and --policy.type=expert beside it)
# The learned skill's grid (benchmarks/results/skill): every task at levels 1 and 2, 30 seeds per cell, seeds
# 170000-170029, not used for training or for any choice (480 episodes; about 1.5 h for the skill on 2 cores).
name: skill
episodes: 30
seed: 170000
cells:
  - {task: teach_and_repeat, levels: [1, 2]}
  - {task: click_to_grab, levels: [1, 2]}
  - {task: pick_and_sort, levels: [1, 2]}
  - {task: pick_and_stack, levels: [1, 2]}
  - {task: line_them_up, levels: [1, 2]}
  - {task: stack_them_high, levels: [1, 2]}
  - {task: to_the_sky, levels: [1, 2]}
  - {task: click_to_stack, levels: [1, 2]}
