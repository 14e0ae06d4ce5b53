# A reference part without symmetry: an aluminium angle bracket, a 40 x 20 x 3 mm base with two
# 5.5 mm holes and a 3 mm upright 25 mm tall along its back edge (concave, flat on the tray).
# The mesh is binary PLY in millimetres, the BOP model format (scripts/gen_assets.py; part frame:
# origin at the centre of the footprint, z up). No grasp_frames and no collision primitives:
# simrig synthesises the grasps for the scenario's gripper and decomposes the mesh into convex
# pieces (the holes and the inside corner stay open).
name: aluminium_l_bracket
mesh: l_bracket_mm.ply
units: mm
material: aluminium      # 6061-T6, mill finish
density: 2700.0          # kg/m³
symmetry: {kind: none}
