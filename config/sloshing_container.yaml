# Water sloshing in the container of Alshaya and Alhazza (2022), Sec. 4.1: width
# W = 0.2 m, depth h = 0.02 m, zeta = 0.01. The first five sloshing modes of Eq. 21,
# omega_i = sqrt((2i-1) pi g / W tanh((2i-1) pi h / W)) [rad/s]. No plant: shaper only.
# Sections keyed /**/<node>: they apply to the node under any namespace (-r __ns:=/crane1).
/**/shaper:
  ros__parameters:
    method: wic
    sample_rate: 500.0
    natural_frequencies: [6.8468, 18.4501, 26.5828, 32.4416, 37.1104]
    damping_ratios: [0.01]
    max_acceleration: 1.0
    max_velocity: 0.2
