"""ma2k_bus: collision-free continuous-path planning for the TecQuipment MA2000 arm.

Layers, bottom to top:

- ``ma2k_bus.arm``: the arm model (DH table, joint ranges, unit mapping) and kinematics.
- ``ma2k_bus.world``: obstacles, collision models and scenario files.
- ``ma2k_bus.search``: the pure graph-search core (numpy + stdlib only).
- ``ma2k_bus.microsteps`` and ``ma2k_bus.sequence``: continuous-path steps and sequences.
- ``ma2k_bus.planner``: one call from a scenario to a plan.
- ``ma2k_bus.cli``: the ``ma2k`` command.
"""

__version__ = "0.1.0"
