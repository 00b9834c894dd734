# Garus, example 2: the same wrench allocated with the Walsh matrix (eq. 17-23).
# W = [w0; sign(T)] = [[1,1,1,1],[1,1,-1,-1],[1,-1,1,-1],[1,-1,-1,1]]; the paper uses
# t31 = 0.3325 for Q, which moves f by ~0.01 N: inside the printed tolerance.
params_file: params/ukwial.yaml
wrench: {surge: 300.0, sway: -50.0, yaw: 10.0}
thrusters: [hfl, hfr, hrl, hrr, vert]
exact: [67.47121031992477, 103.95736110864667, -119.01760207250209, -52.410969356069344, 0.0]
closed_form_tolerance: 1.0e-9
iterative_tolerance: 1.0e-6
printed: [67.5, 104.0, -119.1, -52.4, 0.0]
printed_tolerance: 0.1
walsh: [[1, 1, 1, 1], [1, 1, -1, -1], [1, -1, 1, -1], [1, -1, -1, 1]]
