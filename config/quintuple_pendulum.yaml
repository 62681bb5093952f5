# The five-pendulum rig of Alshaya and Alhazza (2022), Table 1: a gantry jib carrying
# five point masses on massless cables. Shaper and simulated plant.
# Sections keyed /**/<node>: they apply to the node under any namespace (-r __ns:=/crane1).
/**/shaper:
  ros__parameters:
    method: pic
    sample_rate: 500.0
    # Linear natural frequencies of the Table 1 model [rad/s], from the plant's own
    # linearisation to 5 digits (the paper prints them rounded: 4.71, 10.3, 17.4, 20.9,
    # 30.6; the shortest PIC is sensitive to +-1 % in its highest modes, so the rounding
    # would leave a residual on the simulated plant).
    natural_frequencies: [4.7130, 10.268, 17.410, 20.906, 30.570]
    damping_ratios: [0.0]
    max_acceleration: 0.9
    max_velocity: 0.3
    command_length: 0.0
    initial_position: 0.0
/**/plant:
  ros__parameters:
    masses: [0.21, 0.11, 0.21, 0.11, 0.11]
    lengths: [0.15, 0.15, 0.10, 0.10, 0.10]
    gravity: 9.81
    joint_damping: [0.0]
    rate: 1000.0
    initial_position: 0.0
