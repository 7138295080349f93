name: q
scans:
  - file: a.ply
    pose: {translation: [1, 2, 3], quaternion: [0, 0, 0, 1]}
  - b.xyz
