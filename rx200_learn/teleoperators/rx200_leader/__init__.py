"""Teleoperator ``rx200_leader``: a second RX200 with its torque off (``config_rx200_leader.RX200LeaderConfig``,
``rx200_leader.RX200Leader``)."""
