stage: initial_alignment
resolution: 0.001
pairs:
  - source: a
    target: b
    accepted: true
    method: fpfh
    transform: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    fitness: 0.5
    inlier_rmse: 0.001
    inliers: 10
    overlap: 0.4
  - source: b
    target: c
    accepted: false
    reason: no overlap
    transform: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
