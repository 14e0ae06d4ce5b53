# A reference part with a discrete symmetry: an ISO 4032 M12 hexagon nut, 18 mm across flats,
# 10.8 mm thick, machined steel. The mesh is exported in millimetres as a CAD tool writes it
# (scripts/gen_assets.py; part frame: origin at the centre of the bottom face, z along the axis).
# No grasp_frames and no collision primitives: simrig synthesises the grasps for the scenario's
# gripper and decomposes the mesh into convex pieces (the bore stays open).
name: steel_hex_nut
mesh: hex_nut_mm.stl
units: mm
material: steel          # bright machined carbon steel
density: 7850.0          # kg/m³
symmetry:                # the mesh shows it too (simrig warns when a declaration contradicts it)
  kind: discrete
  axis: [0.0, 0.0, 1.0]
  order: 6
