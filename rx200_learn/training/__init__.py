"""Training on LeRobot datasets: ``train`` (the lerobot-train command with presets and the ``--inputs`` views;
rx200-train), ``dagger`` (DAgger rounds of takeover recording, fine-tuning and evaluation; rx200-dagger), ``views``
(a dataset without its videos, with the tool-state or truth features) and ``memory`` (the frame table held in memory
for lerobot-train)."""
