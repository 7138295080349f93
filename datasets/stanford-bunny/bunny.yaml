# The Stanford bunny: ten Cyberware range scans, each in its own scanner frame, no pose given.
# Data: $SCAN2MESH_DATA/stanford-bunny (see datasets/fetch-bunny.sh), else ../shared/datasets.
name: stanford-bunny
workspace: work
units: m
threads: 0
seed: 1
scans:
  directory: ${SCAN2MESH_DATA:-../../../shared/datasets}/stanford-bunny
  glob: "*.ply"
# Used only by `scan2mesh evaluate`, never by the pipeline.
ground_truth: ${SCAN2MESH_DATA:-../../../shared/datasets}/stanford-bunny/bun.conf
reference_mesh: ${SCAN2MESH_DATA:-../../../shared/datasets}/stanford-bunny/reconstruction/bun_zipper.ply
stages:
  preprocess:
    voxel_size: auto
  export:
    formats: [ply, obj]
