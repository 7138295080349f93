name: demo
workspace: ../out//ws
units: mm
threads: 3
seed: 42
scans: [a.ply, {file: b.xyz, name: bee, pose: {matrix: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}}]
ground_truth: poses.conf
reference_mesh: a.ply
stages:
  test:
    iterations: 12
    radius: 0.5
    mode: accurate
    enabled: false
    weight: 2
    label: x
    up: [0, 1, 0]
