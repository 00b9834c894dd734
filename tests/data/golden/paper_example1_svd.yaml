# Garus, example 1: the Ukwial horizontal subsystem allocated by SVD (eq. 11-16).
# Reconstructed in ../shared/paper/NOTES.md; the exact values are f = T+ tau computed in
# rational arithmetic from the printed T (0.875, 0.485, 0.332), so every closed-form method
# must match them to rounding error.
params_file: params/ukwial.yaml
wrench: {surge: 300.0, sway: -50.0, yaw: 10.0}
thrusters: [hfl, hfr, hrl, hrr, vert]
exact: [67.47121031992477, 103.95736110864667, -119.01760207250209, -52.410969356069344, 0.0]
closed_form_tolerance: 1.0e-9   # N: double-precision rounding of a 3x4 solve
iterative_tolerance: 1.0e-6     # N: wls (slack penalty 1e12, ~1e-9 N) and qp (Clarabel tolerance 1e-9)
printed: [67.5, 104.0, -119.1, -52.4, 0.0]
printed_tolerance: 0.1          # N: the paper rounds, and used rounded singular values (119.1)
# Singular values of the horizontal T; the paper prints 1.749, 0.967, 0.664.
singular_values: [1.750, 0.970, 0.664]
singular_value_tolerance: 5.0e-4
# U = diag(1, -1, 1) (NOTES.md), for V's columns signed so that they match the paper's
# solution: each singular pair (u, v) is defined up to a common sign, so the test fixes the sign
# of each pair by v's first entry and then compares U itself.
u: [[1, 0, 0], [0, -1, 0], [0, 0, 1]]
# First entries of the paper's right singular vectors, V^T = S^-1 U^T T: [0.5, -0.5, 0.5].
v_first: [0.5, -0.5, 0.5]
