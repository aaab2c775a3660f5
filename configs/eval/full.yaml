# rx200-eval --policy.type=... --suite=configs/eval/full.yaml --workers=2
# The seven course tasks at every level, 30 held-out seeds per cell (840 episodes; the expert takes about an hour on
# 2 cores). click_to_stack (skill data, not a course task) is not in it: --task=click_to_stack --level=all.
name: full
episodes: 30
seed: 100000
cells:
  - {task: teach_and_repeat, levels: all}
  - {task: click_to_grab, levels: all}
  - {task: pick_and_sort, levels: all}
  - {task: pick_and_stack, levels: all}
  - {task: line_them_up, levels: all}
  - {task: stack_them_high, levels: all}
  - {task: to_the_sky, levels: all}
