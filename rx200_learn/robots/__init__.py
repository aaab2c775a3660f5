"""LeRobot robots: ``rx200_follower`` (the real RX200). One package per robot, as in ``lerobot.robots``: its config
``config_<name>.py`` and its implementation ``<name>.py`` side by side (LeRobot finds the class from the config's
module). Importing these packages is cheap; nothing touches a port until ``connect()``.
"""
