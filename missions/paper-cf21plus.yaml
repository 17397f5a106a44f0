# The seed paper's mission flown by today's Crazyflie 2.1+ (vehicle.profile: cf21plus): the same waypoints,
# constraints and gains; mass and T_limit follow the profile (31.8 g, 4 x 0.12 N / 0.0318 kg = 15.09 m/s^2).
# Otherwise as missions/paper.yaml, the seed paper's mission, value by value:
# Table 1 (trajectory constraints), Table 2 (tracker gains), section 5.2 (eps_c), section 5.3 (hover).
# Schema: docs/mission-file.md. World frame z-up, SI units, units in the key names.
schema_version: 1
name: paper-table-1-cf21plus
waypoints:
  positions_m: [[0, 0, 0], [0.5, 2, 1], [1.5, 2, 1], [2, 0, 0]]   # Table 1: waypoints W (section 5.1)
  times_s: [0, 5, 10, 15]                                        # Table 1: time instants {0, 5, 10, 15} s
boundary:                                                        # Table 1: rest at t0 = 0 and tf = 15 s
  initial_velocity_m_s: [0, 0, 0]                                # Table 1: velocity(0) = 0
  initial_acceleration_m_s2: [0, 0, 0]                           # Table 1: acceleration(0) = 0
  final_velocity_m_s: [0, 0, 0]                                  # Table 1: velocity(15) = 0
  final_acceleration_m_s2: [0, 0, 0]                             # Table 1: acceleration(15) = 0
limits:
  eps_d_deg: 5                  # Table 1: |phi|, |theta| <= eps_d = 5 deg, eq. (29)
  delta_g_over_g: 0.05          # Table 1: g - delta_g <= T <= g + delta_g, delta_g = 0.05 g, eq. (30)
  # thrust_limit_m_s2 omitted: the cf21plus profile's 15.09 m/s^2 (eq. 4); more would be refused
  g_m_s2: 9.81                  # gravity (the project's G)
spline:
  degree: 5                     # project choice (the paper does not list the B-spline settings)
  control_points: 20            # project choice: enough freedom that (31) is active (cost ratio in docs/planner.md)
  constraint_mode: certified    # section 3.3: constraints guaranteed continuously (Stoican et al. 2017)
  samples: 100                  # used only by constraint_mode: sampled
  refine: 4                     # certified mode: each knot interval split in 4 (certified cost within 0.1 % of sampled)
tracker:
  rate_hz: 100                  # project choice: tracker rate
  eps_c_deg: 8                  # section 5.2: eps_c >= 7.79 deg from eq. (52), "we take eps_c = 8 deg"
  yaw_rate_deg_s: 0             # section 5.2: the yaw-rate input is 0
  gains:                        # Table 2: K_q1, K_q2 of eq. (40)
    x: {k1: 1, k2: 2}           # Table 2: u_x
    y: {k1: 1, k2: 2}           # Table 2: u_y
    z: {k1: 2, k2: 3}           # Table 2: u_z
flight:
  hover_s: 5                    # section 5.3: hover at the final position for 5 s after the 15 s trajectory
vehicle:
  profile: cf21plus             # protocols/vehicle_profiles.py: linear thrust16 (0.12 N per motor), 31.8 g
  start: airborne               # the paper starts in hover at the first waypoint
  floor_z_m: -1.0               # project choice: the paper's origin is its start hover point; the floor is 1 m below
room:                           # project choice: the paper lists six anchors but not where; these surround
  anchors_m:                    # the trajectory (x, y in [0, 2] m) in a 4 x 4 x 3 m room with its floor at z = -1
    - [-1.0, -1.0, -0.9]
    - [3.0, -1.0, 1.9]
    - [3.0, 3.0, -0.9]
    - [-1.0, 3.0, 1.9]
    - [1.0, -1.0, 0.5]
    - [1.0, 3.0, 0.5]
link:
  url: sitl                     # the software-in-the-loop emulator
