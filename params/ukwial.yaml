# Ukwial, the Polish Navy ROV of J. Garus, "Optimization of Thrust Allocation for Remotely
# Operated Vehicle" (Fig. 2): 4 horizontal thrusters for surge, sway and yaw, 1 vertical for heave.
#
# Frame: the paper's marine body frame, FRD: x forward, y starboard, z down, yaw positive
# clockwise seen from above. A wrench for this file must use the same axes.
#
# The horizontal columns are the paper's T verbatim (see ../shared/paper/NOTES.md):
#       hfl    hfr    hrl    hrr
#   X  0.875  0.875 -0.875 -0.875
#   Y  0.485 -0.485  0.485 -0.485
#   N  0.332 -0.332 -0.332  0.332
# They are given as `effectiveness` because the printed values are rounded: (0.875, 0.485) is
# not a unit vector (0.875^2 + 0.485^2 = 1.00085), so no exact geometry reproduces them, and the
# paper's examples (f = [67.471, 103.957, -119.018, -52.411] N for tau = [300, -50, 10]) need
# them exactly. The geometry they round from, in the paper's planar form, is
#   hfl: alpha_deg  29, distance 0.40 m, phi_deg  -27.1   (front, port side, toe-in)
#   hfr: alpha_deg -29, distance 0.40 m, phi_deg   27.1
#   hrl: alpha_deg 151, distance 0.40 m, phi_deg -152.9
#   hrr: alpha_deg -151, distance 0.40 m, phi_deg 152.9
# which gives T to 3 decimals (tests/data/ukwial_planar.yaml, checked by the tests).
/**:                                    # any node name (rename freely); "thrust_allocator:" or "/ns/name:" targets one node
  ros__parameters:
    method: wls                         # qp | wls | pseudoinverse | svd | walsh; default wls
    saturation: redistribute            # clip | scale | redistribute (pseudoinverse, svd, walsh); default redistribute
    svd_floor: 1.0e-9                   # svd: singular values below this x the largest count as 0; default 1e-9
    dofs: [surge, sway, heave, yaw]     # the rows of T
    body_frame: base_link_frd           # frame_id of incoming wrenches ("" is accepted too)
    publish_thruster_topics: false      # also thrusters/<name>/cmd_thrust (std_msgs/Float64, N); default false
    wrench_timeout: 0.5                 # s without a valid wrench before zero thrust; default 0.5
    dof_priority:                       # larger = gives way last when saturated (qp, wls); default 1.0 each
      surge: 1.0
      sway: 1.0
      heave: 1.0
      yaw: 1.0
    thruster_names: [hfl, hfr, hrl, hrr, vert]
    curves:
      ukwial_propeller:                 # paper Fig. 1: thrust -> propeller revolutions
        type: quadratic                 # f = K n|n|
        k_forward: 0.06                 # N/(rev/s)^2: 150 N at 50 rev/s
        k_reverse: 0.045                # N/(rev/s)^2: reverse thrust is weaker
        unit: rev/s
    thrusters:
      hfl:
        effectiveness: [0.875, 0.485, 0.0, 0.0, 0.0, 0.332]     # [Fx, Fy, Fz, Mx, My, Mz] per N
        min_thrust: -150.0              # N
        max_thrust: 150.0               # N
        weight: 1.0                     # diagonal of H (larger = used less); default 1.0
        curve: ukwial_propeller         # curves.<name> block; "" (default) = command is the thrust in N
        enabled: true                   # false = faulted, gets 0 N; default true
        max_rate: 0.0                   # N/s, 0 (default) = no rate limit
      hfr:
        effectiveness: [0.875, -0.485, 0.0, 0.0, 0.0, -0.332]
        min_thrust: -150.0
        max_thrust: 150.0
        weight: 1.0
        curve: ukwial_propeller
      hrl:
        effectiveness: [-0.875, 0.485, 0.0, 0.0, 0.0, -0.332]
        min_thrust: -150.0
        max_thrust: 150.0
        weight: 1.0
        curve: ukwial_propeller
      hrr:
        effectiveness: [-0.875, -0.485, 0.0, 0.0, 0.0, 0.332]
        min_thrust: -150.0
        max_thrust: 150.0
        weight: 1.0
        curve: ukwial_propeller
      vert:
        position: [0.0, 0.0, 0.0]       # m, at the centre of gravity
        direction: [0.0, 0.0, 1.0]      # positive thrust pushes down (+z in FRD): heave
        min_thrust: -150.0
        max_thrust: 150.0
        weight: 1.0
        curve: ukwial_propeller
