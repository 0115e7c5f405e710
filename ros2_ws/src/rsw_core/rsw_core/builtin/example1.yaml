name: example1
description: >-
  Example 1 of the paper: two 2x2 modes with 2 inputs, the published Theorem 2 gains, attack
  rates 0.13 and deception bound 0.13. The paper does not state x0, the dwell used in its
  figures, or how x_a was generated: x0 = [1, -1], periodic dwell 10 (>= the stated tau_d*
  8.1838) and x_a uniform in the ball are rsw's choices.
sample_time: 1.0
system:
  A:
    - [[0.88, 0.23], [0.84, -0.47]]
    - [[0.99, -0.08], [-0.39, -0.33]]
  B:
    - [[-0.77, -0.33], [-0.31, 0.50]]
    - [[0.47, 0.31], [0.60, -0.55]]
controller:
  K:
    - [[0.7848, 0.0864], [0.2825, 0.3376]]
    - [[-1.6734, 1.9332], [0.0410, 0.1545]]
attack:
  alpha_bar: 0.13
  beta_bar: 0.13
  gamma: 0.13
  generator: ball
switching:
  law: time
  kind: periodic
  dwell: 10
  initial_mode: 1
design:
  rho_s: 0.15
  rho_u: 0.3
  mu: 1.1
stated:
  epsilon: 1.7389
  tau_d_star: 8.1838
x0: [1.0, -1.0]
steps: 200
seed: 1
