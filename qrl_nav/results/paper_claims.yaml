# The paper's claims as data, for `qrl-nav claims` (qrl_nav/results/claims.py).
#
# Every comparison is between two models on a per-seed score, the seed being the unit:
# a seed's score is the mean over the three mazes of its runs' success rate (metric
# success_rate) or of their mean test reward divided by the maze's t1 threshold (metric
# reward; 12.0, 13.5, 14.5, so each maze weighs alike). A seed counts for a model only
# where it has a finished run on every maze.
#
# kind better: the second model of each pair is better (one-sided permutation tests).
# kind comparable: the two are within `margin` of each other (two one-sided tests).
# A claim of several pairs has their p-values Holm-corrected together; it is supported
# when every pair is, contradicted when any pair is significantly the other way.
alpha: 0.05
margin: 0.2  # "comparable": within 0.2 of success rate, the mean over mazes
claims:
  - id: a1
    text: q_8_3 is comparable to c_256_256 in success rate, with 257x fewer weights
    kind: comparable
    metric: success_rate
    pairs: [[q_8_3, c_256_256]]
  - id: a2
    text: q_8_5 is comparable to c_256_256 in success rate, with 160x fewer weights
    kind: comparable
    metric: success_rate
    pairs: [[q_8_5, c_256_256]]
  - id: a3
    text: q_8_5 is comparable to c_16_16, the MLP of the same 851 weights
    kind: comparable
    metric: success_rate
    pairs: [[q_8_5, c_16_16]]
  - id: b1
    text: circuits do better with more layers and more qubits
    kind: better
    metric: success_rate
    pairs: [[q_4_3, q_4_5], [q_4_3, q_8_3], [q_4_5, q_8_5], [q_8_3, q_8_5]]
  - id: b2
    text: hybrid circuits do better with more layers and more qubits
    kind: better
    metric: success_rate
    pairs: [[h_4_3, h_4_5], [h_4_3, h_8_3], [h_4_5, h_8_5], [h_8_3, h_8_5]]
  - id: c1
    text: q_8_5 has the best reward among the models of at most ~1,000 weights
    kind: better
    metric: reward
    pairs: [[q_4_3, q_8_5], [q_4_5, q_8_5], [q_8_3, q_8_5], [h_4_3, q_8_5], [h_4_5, q_8_5],
            [h_8_3, q_8_5], [h_8_5, q_8_5], [c_7_7, q_8_5], [c_10_10, q_8_5],
            [c_12_12, q_8_5], [c_16_16, q_8_5]]
