"""Training on LeRobot datasets: ``train`` (the lerobot-train command with presets and the ``--inputs`` views;
rx200-train) and ``dagger`` (DAgger rounds of takeover recording, fine-tuning and evaluation; rx200-dagger)."""
