# BlueROV2 Heavy (params/bluerov2_heavy.yaml) by the generalised Walsh method: two W4 groups.
# Horizontal {surge, sway, yaw} on front_starboard, front_port, rear_starboard, rear_port:
#   surge = (1/sqrt2) [+ + - -] (row 1), sway = (1/sqrt2) [+ - + -] (row 3),
#   yaw = (0.24/sqrt2) [+ - - +] (row 2; moment arm 0.14 + 0.10 m).
# Vertical {heave, roll, pitch} on the four verticals:
#   heave = 1 [+ + + +] (row 0, the constant row), roll = -0.22 [+ - + -] (row 3, y = -+0.22 m),
#   pitch = -0.12 [+ + - -] (row 1, x = +-0.12 m).
# f_j = (1/4) sum_i w_ij tau_i / q_i (eq. 23), computed by hand in double precision, e.g.
# vertical_front_starboard = (30/1 + 2/(-0.22) + (-3)/(-0.12)) / 4 = 11.4772727...
# Nothing saturates (|f| < 40 N), so walsh, pseudoinverse and svd give this to rounding.
params_file: params/bluerov2_heavy.yaml
wrench: {surge: 60.0, sway: -20.0, heave: 30.0, roll: 2.0, pitch: -3.0, yaw: 5.0}
thrusters: [front_starboard, front_port, rear_starboard, rear_port, vertical_front_starboard, vertical_front_port, vertical_rear_starboard, vertical_rear_port]
exact: [21.50783126109082, 20.91857561010203, -35.64996688482177, -6.77643998637108, 11.477272727272727, 16.022727272727273, -1.0227272727272734, 3.5227272727272734]
# Rounding of a few flops on values of ~50: 1e-12 N would do; 1e-9 N as for the paper's examples.
closed_form_tolerance: 1.0e-9
