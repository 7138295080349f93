name: demo
scans:
  - a.ply
  - ./sub/../b.xyz
