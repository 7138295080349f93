name: [demo]
threads: many
seed: -1
scans: [a.ply, missing.ply]
stages:
  test:
    iteratons: 5
    radius: -0.1
  nope: {}
