stage: pairwise_icp
pairs:
  - source: a
    target: b
    accepted: true
    method: point_to_plane
    transform: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    iterations: 7
    converged: true
    termination: small step
    information:
      - [1, 0, 0, 0, 0, 0]
      - [0, 1, 0, 0, 0, 0]
      - [0, 0, 1, 0, 0, 0]
      - [0, 0, 0, 1, 0, 0]
      - [0, 0, 0, 0, 1, 0]
      - [0, 0, 0, 0, 0, 1]
    plane_information:
      - [1, 0, 0, 0, 0, 0]
      - [0, 1, 0, 0, 0, 0]
      - [0, 0, 1, 0, 0, 0]
      - [0, 0, 0, 1, 0, 0]
      - [0, 0, 0, 0, 1, 0]
      - [0, 0, 0, 0, 0, 1]
    degenerate: true
    constraint: {translation_ratio: 0.01, rotation_ratio: 0.5, translation_weakest: [1, 0, 0], rotation_weakest: [0, 0, 1], centre: [0, 0, 0]}
    weak_directions:
      - {kind: translation, direction: [1, 0, 0], ratio: 0.01, motion: [0, 0, 0, 1, 0, 0]}
    error_trace: [0.1, 0.01, 0.001]
