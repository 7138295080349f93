# Two real outdoor LiDAR scans (sparse rings, (0,0,0) no-returns), each in its sensor's frame, no
# pose given. Data: $SCAN2MESH_DATA/lidar-pair (see datasets/fetch-lidar-pair.sh), else
# ../shared/datasets. Every option is at its default: the same defaults as the bunny's.
name: lidar-pair
workspace: work
units: m
threads: 0
seed: 1
scans:
  directory: ${SCAN2MESH_DATA:-../../../shared/datasets}/lidar-pair
  glob: "*.ply"
# Used only by `scan2mesh evaluate`, never by the pipeline (target = world).
ground_truth: ${SCAN2MESH_DATA:-../../../shared/datasets}/lidar-pair/pair.conf
