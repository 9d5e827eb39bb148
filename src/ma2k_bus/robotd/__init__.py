"""The robot side: the MA2000 controller simulator (:mod:`~ma2k_bus.robotd.controller`),
the host control library in the original layers (:mod:`~ma2k_bus.robotd.host`), the
safety checks (:mod:`~ma2k_bus.robotd.safety`), the daemon that owns a robot
(``ma2k robotd``, :mod:`~ma2k_bus.robotd.daemon`) and the client that commands it
(:mod:`~ma2k_bus.robotd.client`)."""
