"""Teleoperator ``rx200_keyboard``: keyboard end-effector jogging through the analytic IK
(``config_rx200_keyboard.RX200KeyboardConfig``, ``rx200_keyboard.RX200Keyboard``); ``keyboard`` holds the key map
and the jog itself, shared with the recorder's keyboard source (``rx200_learn.data.sources.teleop``)."""
