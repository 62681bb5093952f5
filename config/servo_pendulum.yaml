# A 4000 kg payload on a 12 m rope under a 1500 kg trolley pushed by a servo drive:
# a crane-sized single pendulum, where the drive's loop and the payload's reaction on the
# trolley shift the swing mode off the pendulum formula.
/**/shaper:
  ros__parameters:
    method: pic
    sample_rate: 500.0
    # The pendulum formula sqrt(g / l) = sqrt(9.81 / 12) [rad/s], as a design would take
    # it from the rope length. With the servo below, the plant's swing mode is 2.8 % lower
    # (0.8790 rad/s, damping ratio 0.0115: python -m shaped_cmd_ros.plant.report with this
    # file prints the table), the kind of error a band design (frequency_tolerance) covers.
    natural_frequencies: [0.90416]
    damping_ratios: [0.0]
    # 0.3 m/s^2 (3 % of g) keeps the payload's trailing angle under 2 deg and the drive
    # force of the rigid 5500 kg near 1.7 kN, well inside max_force; 0.5 m/s is a moderate
    # trolley speed for a 4 t load and is reached within a swing period (7 s).
    max_acceleration: 0.3
    max_velocity: 0.5
    initial_position: 0.0
/**/plant:
  ros__parameters:
    masses: [4000.0]
    lengths: [12.0]
    gravity: 9.81
    joint_damping: [0.0]
    rate: 1000.0
    initial_position: 0.0
    drive: servo
    trolley_mass: 1500.0
    # Position loop tuned on the rigid 5500 kg: Kp = 5500 * 3^2 N/m, Kd = 2 * 0.7 * 3 *
    # 5500 N s/m, feedforward 5500 kg * a_ref. 3 rad/s is a moderate position-loop
    # bandwidth for a crane trolley, over three times the swing frequency.
    drive_bandwidth: 3.0
    drive_damping: 0.7
    drive_feedforward: true
    max_force: 10000.0
