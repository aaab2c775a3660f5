"""Demonstration datasets: a Source (expert, keyboard, click, policy, replay) drives a Backend (sim env or real
arm) and every finished episode is committed to a LeRobotDataset v3 (``rx200-record``, ``rx200-dataset-info``)."""
