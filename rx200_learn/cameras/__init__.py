"""LeRobot cameras: ``rx200_l515`` (the overhead L515). One package per camera, ``config_<name>.py`` beside
``<name>.py``. Importing these packages is cheap; pyrealsense2 is needed only to open the camera.
"""
