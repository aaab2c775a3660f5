"""The real RX200's shared pieces, under and around the LeRobot devices (``rx200_learn.robots``,
``rx200_learn.teleoperators``, ``rx200_learn.cameras``).

Modules, one job each: ``errors``, ``servos`` (ids, models, units), ``bus`` (the servo chain on LeRobot's
Dynamixel bus), ``calibration`` (zero-pose fit), ``motion`` (timed moves, safe stop), ``safety`` (episode checks);
on the follower: ``backend`` (RealArmBackend for recorders), ``replay`` (rx200-replay's work), ``teach``
(rx200-teach's work). Importing this package is cheap; nothing here touches a port until ``connect()``.
"""
