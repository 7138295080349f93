scan2mesh_manifest: 1
project: demo
stages:
  preprocess:
    status: done
    version: 0.1.0
    config_digest: abc
    inputs: {scans/a.ply: 01ab}
    outputs: {work/a.ply: 02cd}
    started: 2026-01-01T00:00:00Z
    wall_seconds: 1.5
    cpu_seconds: 2
    peak_rss_mb: 10
    summary: [kept 10 points]
    metrics: {points: 10, list: [1, 2]}
  surface:
    status: failed
    message: no points
