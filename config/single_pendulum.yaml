# A single 1 m pendulum (1 kg) under a trolley: omega = sqrt(g / l) = 3.1321 rad/s.
# Sections keyed /**/<node>: they apply to the node under any namespace (-r __ns:=/crane1).
/**/shaper:
  ros__parameters:
    method: pic
    sample_rate: 500.0
    natural_frequencies: [3.1321]
    damping_ratios: [0.0]
    max_acceleration: 1.0
    max_velocity: 0.5
/**/plant:
  ros__parameters:
    masses: [1.0]
    lengths: [1.0]
    gravity: 9.81
    joint_damping: [0.0]
    rate: 1000.0
