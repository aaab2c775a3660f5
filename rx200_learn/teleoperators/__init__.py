"""LeRobot teleoperators: ``rx200_leader`` (a second RX200 moved by hand) and ``rx200_keyboard`` (end-effector jogging
from the keyboard). One package per teleoperator, as in ``lerobot.teleoperators``: ``config_<name>.py`` beside
``<name>.py``. Importing these packages is cheap.
"""
