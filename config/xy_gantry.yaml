# An x-y gantry carrying the five-pendulum load of Alshaya and Alhazza (2022), Table 1:
# the load swings in both planes with the same modes (one cable), so the PIC of both
# axes is the same and every move is a straight line. Each axis has limits of its own:
# the bridge (x) up to 0.3 m/s, the trolley (y) up to 0.25 m/s.
# Sections keyed /**/<node>: they apply to the node under any namespace (-r __ns:=/crane1).
/**/shaper_xy:
  ros__parameters:
    method: pic
    sample_rate: 500.0
    # The quintuple rig's linear natural frequencies [rad/s] (see quintuple_pendulum.yaml).
    natural_frequencies: [4.7130, 10.268, 17.410, 20.906, 30.570]
    damping_ratios: [0.0]
    max_acceleration: [0.9, 0.9]
    max_velocity: [0.3, 0.25]
    initial_position: [0.0, 0.0]
    joint_names: [trolley_x, trolley_y]
# The simulated plant: the same five-pendulum load (quintuple_pendulum.yaml) under an x-y
# trolley, a planar pendulum per axis (exact to first order), the same drive on both axes.
/**/plant:
  ros__parameters:
    masses: [0.21, 0.11, 0.21, 0.11, 0.11]
    lengths: [0.15, 0.15, 0.10, 0.10, 0.10]
    gravity: 9.81
    joint_damping: [0.0]
    rate: 1000.0
    axes: 2
    initial_position: 0.0
    initial_position_y: 0.0
