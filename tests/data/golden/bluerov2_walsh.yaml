# BlueROV2 (params/bluerov2.yaml) by the generalised Walsh method: a W4 and a W2 group.
# Horizontal {surge, sway, yaw}: as in bluerov2_heavy_walsh.yaml (the same four thrusters).
# Vertical {heave, roll} on vertical_starboard (y = -0.11 m), vertical_port (y = +0.11 m):
#   heave = 1 [+ +] (row 0 of W2), roll = -0.11 [+ -] (row 1).
# f_j = (1/n) sum_i w_ij tau_i / q_i (eq. 23), by hand: vertical_starboard =
# (30/1 + 2/(-0.11)) / 2 = 5.9090909..., vertical_port = (30 - 2/(-0.11)) / 2 = 24.0909090...
params_file: params/bluerov2.yaml
wrench: {surge: 60.0, sway: -20.0, heave: 30.0, roll: 2.0, yaw: 5.0}
thrusters: [front_starboard, front_port, rear_starboard, rear_port, vertical_starboard, vertical_port]
exact: [21.50783126109082, 20.91857561010203, -35.64996688482177, -6.77643998637108, 5.909090909090908, 24.090909090909093]
closed_form_tolerance: 1.0e-9
