"""The model's shared names: wheels, states, inputs, residual rows, the dynamic inputs.

The bottom of :mod:`sbtv.model`: the vehicle equations, the architectures, the stability
analysis and the problem layer all read these lists, and this module imports nothing, so no
module of the package needs a name from one above it.
"""

from __future__ import annotations

WHEELS = (1, 2, 3, 4)
"""Wheel indices as in the thesis: 1 FL, 2 FR, 3 RL, 4 RR."""
CORNERS = {1: ("front", 1), 2: ("front", -1), 3: ("rear", 1), 4: ("rear", -1)}
"""Wheel -> (axle, side: +1 left, -1 right)."""

STATE_NAMES = ["heave", "roll", "pitch", "z1", "z2", "z3", "z4", "rack",
               "omega1", "omega2", "omega3", "omega4", "sideslip", "yaw_rate", "speed_rate"]
STATE_UNITS = ["m", "rad", "rad", "m", "m", "m", "m", "m",
               "rad/s", "rad/s", "rad/s", "rad/s", "rad", "rad/s", "m/s^2"]
INPUT_NAMES = ["motor_torque_left", "motor_torque_right", "brake_torque", "rack_force"]
INPUT_UNITS = ["N m", "N m", "N m", "N"]
OPERATING_NAMES = ["speed", "mu"]
OPERATING_UNITS = ["m/s", "-"]
RESIDUAL_NAMES = ["chassis_x", "chassis_y", "chassis_z", "chassis_roll", "chassis_pitch",
                  "chassis_yaw", "susp1", "susp2", "susp3", "susp4", "rack",
                  "spin1", "spin2", "spin3", "spin4"]

DYN_POSITIONS = ["heave", "roll", "pitch", "z1", "z2", "z3", "z4", "rack"]
"""The position states of the linearised equations of motion (:func:`build_dynamic_residual`),
entries of STATE_NAMES; their rates and accelerations are the first 16 ``dyn`` inputs."""
DYN_VELOCITIES = ["sideslip", "yaw_rate", "omega1", "omega2", "omega3", "omega4"]
"""The velocity states (entries of STATE_NAMES); the rates of side slip, yaw rate and the
wheel spins beyond their QSS values are the last 6 ``dyn`` inputs."""
LAG_NAMES = [f"sx{i}_lag" for i in WHEELS] + [f"sy{i}_lag" for i in WHEELS]
"""The tyres' lagged slips beyond the kinematic ones (s_lagged - s_kinematic, the last 8
``dyn`` inputs): the states of the first-order tyre dynamics (:mod:`sbtv.model.stability`)."""
DYN_NAMES = ([f"{n}_rate" for n in DYN_POSITIONS] + [f"{n}_acc" for n in DYN_POSITIONS]
             + ["sideslip_rate", "yaw_acc"] + [f"omega{i}_acc" for i in WHEELS]
             + LAG_NAMES)
Q_OF_POSITION = [2, 3, 4, 6, 7, 8, 9, 10]
"""Generalised-coordinate index (q) of each DYN_POSITIONS entry (the rear rack, where the
structure has it, is q[11])."""
