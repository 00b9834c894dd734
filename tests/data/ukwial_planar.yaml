# The Ukwial horizontal thrusters in the paper's planar form (alpha, d, phi), FRD frame.
# Column = [cos a, sin a, d sin(a - phi)]: reproduces the paper's T to 3 decimals.
/**:
  ros__parameters:
    dofs: [surge, sway, yaw]
    thruster_names: [hfl, hfr, hrl, hrr]
    thrusters:
      hfl: {alpha_deg: 29.0, distance: 0.40, phi_deg: -27.1, min_thrust: -150.0, max_thrust: 150.0}
      hfr: {alpha_deg: -29.0, distance: 0.40, phi_deg: 27.1, min_thrust: -150.0, max_thrust: 150.0}
      hrl: {alpha_deg: 151.0, distance: 0.40, phi_deg: -152.9, min_thrust: -150.0, max_thrust: 150.0}
      hrr: {alpha_deg: -151.0, distance: 0.40, phi_deg: 152.9, min_thrust: -150.0, max_thrust: 150.0}
