name: grasp_from_below
mesh: ../../../sim/parts/brass_bushing/bushing.stl
material: brass
density: 8470.0
symmetry: {kind: continuous, axis: [0.0, 0.0, 1.0]}
grasp_frames:
  - {name: g, position: [0.0, 0.0, 0.02], rpy: [0.0, 0.0, 0.0]}
