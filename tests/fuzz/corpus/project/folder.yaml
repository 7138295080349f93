name: demo
scans:
  directory: scans
  glob: "*.ply"
initial_poses: ${S2M_FUZZ_UNSET:-poses.conf}
stages:
  test:
    radius: auto
