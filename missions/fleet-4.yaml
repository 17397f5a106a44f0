# Four Crazyflies in the paper's room (missions/paper.yaml), their paths crossing; schema: docs/mission-file.md,
# "Fleet missions". Shared settings are the paper's (Table 1, Table 2, section 5); each vehicle has its own
# waypoints (the same time grid), MAVLink system id and link. World frame z-up, SI units.
schema_version: 1
name: fleet-4
fleet:
  separation_m: [0.12, 0.12, 0.3]   # separation ellipsoid radii: Crazyswarm's downwash model (Hoenig et al. 2018)
  separation_refine: 4              # each knot interval of the position spline split in 4 for the hulls
vehicles:
  - id: cf1                         # the paper's own path
    system_id: 1
    waypoints:
      positions_m: [[0, 0, 0], [0.5, 2, 1], [1.5, 2, 1], [2, 0, 0]]
      times_s: [0, 5, 10, 15]
  - id: cf2                         # the paper's path mirrored in y: crosses cf1 twice
    system_id: 2
    waypoints:
      positions_m: [[0, 2, 0], [0.5, 0, 1], [1.5, 0, 1], [2, 2, 0]]
      times_s: [0, 5, 10, 15]
  - id: cf3                         # across the room in x at mid height: crosses both
    system_id: 3
    waypoints:
      positions_m: [[-0.5, 1, 0.5], [1, 1.3, 0.5], [2.5, 1, 0.5]]
      times_s: [0, 7.5, 15]
  - id: cf4                         # back the other way, a little lower
    system_id: 4
    waypoints:
      positions_m: [[2.5, 0.7, 0.3], [1, 0.7, 0.6], [-0.5, 0.7, 0.3]]
      times_s: [0, 7.5, 15]
limits:
  eps_d_deg: 5                  # Table 1, eq. (29)
  delta_g_over_g: 0.05          # Table 1, eq. (30)
  thrust_limit_m_s2: 20.18      # section 2, eq. (4)
  g_m_s2: 9.81
spline:
  degree: 5
  control_points: 20
  constraint_mode: certified    # a fleet is planned certified only
  refine: 4
tracker:
  rate_hz: 100
  eps_c_deg: 8
  yaw_rate_deg_s: 0
  gains:
    x: {k1: 1, k2: 2}
    y: {k1: 1, k2: 2}
    z: {k1: 2, k2: 3}
flight:
  hover_s: 5
  thrust_scale: model           # cf3's plan peaks at 16.4 m/s^2: over s_min = 0.8 of the estimate it would pass full thrust
vehicle:                        # shared by every vehicle (a vehicle's own `vehicle:` keys override these)
  mass_kg: 0.03166
  start: airborne
  floor_z_m: -1.0
room:
  anchors_m:
    - [-1.0, -1.0, -0.9]
    - [3.0, -1.0, 1.9]
    - [3.0, 3.0, -0.9]
    - [-1.0, 3.0, 1.9]
    - [1.0, -1.0, 0.5]
    - [1.0, 3.0, 0.5]
