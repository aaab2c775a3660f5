# rx200-eval --policy.type=... --suite=configs/eval/full.yaml --workers=2
# Every task at every level, 30 held-out seeds per cell (840 episodes; the expert takes about an hour on 2 cores).
name: full
episodes: 30
seed: 100000
cells:
  - {task: all, levels: all}
