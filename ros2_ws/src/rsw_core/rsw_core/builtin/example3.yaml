name: example3
description: >-
  Example 3 of the paper (time-dependent case): the discretized aero-engine model (sampling
  0.1 s), one input, the published Theorem 2 gains. x0 = [1, -1], periodic dwell 10 (>= the
  stated tau_d* 7.9036) and x_a uniform in the ball are rsw's choices; the paper does not
  state them.
sample_time: 0.1
system:
  A:
    - [[0.7152, 0.5893], [0.0051, 0.7392]]
    - [[0.8909, 0.2549], [-0.0003, 0.9233]]
  B:
    - [[0.0155], [0.0044]]
    - [[0.0186], [0.0113]]
controller:
  K:
    - [[-2.4502, -1.3115]]
    - [[-4.3778, -2.5042]]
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
  rho_s: 0.1
  rho_u: 0.4
  mu: 1.1
stated:
  epsilon: 0.0037
  tau_d_star: 7.9036
x0: [1.0, -1.0]
steps: 300
seed: 1
