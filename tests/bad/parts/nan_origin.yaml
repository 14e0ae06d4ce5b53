name: nan_origin
mesh: ../../../sim/parts/brass_bushing/bushing.stl
origin: {position: [.nan, 0.0, 0.0]}
material: brass
density: 8470.0
symmetry: {kind: continuous, axis: [0.0, 0.0, 1.0]}
grasp_frames:
  - {name: g, position: [0.0, 0.0, 0.02], rpy: [3.14159, 0.0, 0.0]}
