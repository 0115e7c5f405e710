name: example3-noisy
description: >-
  Example 3 (time law, the paper's Theorem 2 gains) with Gaussian process noise W_p (1e-5 I in mode
  1, 2e-5 I in mode 2: about 0.003-0.0045 per component and step) and measurement noise V_p = 1e-4 I
  (0.01 per component, a tenth of the deception bound gamma = 0.13). rsw's choice, for the detectors
  of `rsw detect`: small enough that the exact steady-state sup E||xtilde||^2 (rsw moments, about
  0.0016) stays far below the time law's psi (0.065), large enough that the residual is not the
  noise-free monitor's exact test.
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
noise:
  process:
    - [[1.0e-5, 0.0], [0.0, 1.0e-5]]
    - [[2.0e-5, 0.0], [0.0, 2.0e-5]]
  measurement:
    - [[1.0e-4, 0.0], [0.0, 1.0e-4]]
    - [[1.0e-4, 0.0], [0.0, 1.0e-4]]
x0: [1.0, -1.0]
steps: 300
seed: 1
