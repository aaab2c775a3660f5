"""The real RX200 as LeRobot robot ``rx200_follower``: ``config_rx200_follower.RX200FollowerConfig`` and
``rx200_follower.RX200Follower``."""
