stage: x
resolution: 0.+01
pairs: []
