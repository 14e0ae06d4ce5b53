# The Franka Emika Panda and its hand from example-robot-data (untouched; `make robots`
# installs it) with the M12 steel hex nut from its millimetre STL: grasps synthesised for the
# Panda's own fingers, measured from their meshes. `robot:` is panda_bushing.yaml's; `part:` and
# the waypoints (taught in grasp frames) are steel_hex_nut.yaml's.
# Units: metres, radians, seconds, kg, N.
name: panda_hex_nut
seed: 7

cell:
  dt: 0.001                 # physics step (s)
  gravity: [0.0, 0.0, -9.81]
  solver_iterations: 1       # rapier's 4 is sized for 60 Hz steps; at 1 kHz one suffices
  contact_frequency_hz: 100  # soft-contact stiffness (rapier's default 30 Hz is too soft for a 50 g part)
  table: {size: [1.2, 1.0, 0.05], center_xy: [0.3, 0.0], top_z: 0.0, friction: 0.6}
  tray: {center_xy: [0.45, 0.15], inner_size: [0.16, 0.16], wall_height: 0.025, thickness: 0.008}
  place_target: {xy: [0.45, -0.15], yaw: 0.0}

robot:
  urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
  ee_link: panda_hand_tcp
  # Tool pointing down 0.22 m above the tray (the "ready" posture turned towards it).
  home: [0.3218, -0.06, 0.0, -2.448, 0.0, 2.388, 1.1068]
  gripper:
    joints: [panda_finger_joint1, panda_finger_joint2]   # the second one mimics the first
    max_force: 10.0         # N per finger
    speed: 0.05             # m/s
    open_position: 0.02     # m per finger (40 mm opening of the hand's 80 mm)

part:
  model: ../sim/parts/steel_hex_nut/part.yaml
  teach_placement: {offset_xy: [0.0, 0.0], yaw: 0.0}

teaching:
  record_rate_hz: 100
  settle_time: 0.3
  hand: {stiffness: 800.0, damping: 60.0, max_force: 40.0, max_torque: 4.0}
  tremor: {amplitude: 0.0005, frequency_hz: 8.0}
  waypoints:                # taught relative to the part's grasp (synthesised from its mesh)
    - {subtask: approach, frame: grasp,       position: [0.0, 0.0, 0.08],   duration: 2.0}
    - {subtask: grasp,    frame: grasp,       position: [0.0, 0.0, 0.0],    duration: 1.5, gripper: close, dwell: 0.5}
    - {subtask: lift,     frame: grasp,       position: [0.0, 0.0, 0.10],   duration: 1.5}
    - {subtask: transfer, frame: place_grasp, position: [0.0, 0.0, 0.10],   duration: 2.5}
    - {subtask: place,    frame: place_grasp, position: [0.0, 0.0, 0.0015], duration: 1.5, gripper: open, dwell: 0.5}
    - {subtask: retreat,  frame: place_grasp, position: [0.0, 0.0, 0.10],   duration: 1.5}

skill:
  basis_functions: 30
  alpha_z: 25.0
  scaling: travel
  regression: trajectory

camera:                     # OpenCV pinhole; pose = world_from_camera (x right, y down, z forward)
  width: 640
  height: 480
  fx: 900.0
  fy: 900.0
  cx: 319.5
  cy: 239.5
  # Oblique, from beyond the tray (the arm's home is above it): 0.27 m from the part, 52° down.
  pose: {position: [0.62, 0.15, 0.22], rpy: [-2.4725496553992192, 0.0, 1.5707963267948966]}

dataset:
  images: 500
  radius: [0.12, 0.30]      # m from the part
  elevation: [0.2, 1.4]     # rad above the horizontal
  max_roll: 0.5
  background: table         # textured table + distractors (the cell's camera sees the tray); `white` is the paper's case
  randomize: true

training:
  input_size: 128
  epochs: 150               # as steel_hex_nut.yaml (the same part, dataset and net settings)

trials:
  count: 50
  offset_range: [0.04, 0.04]   # m, uniform about the tray centre
  yaw_range: 3.141592653589793

pass_criteria:                # every criterion must hold; a run that places nothing fails
  success_rate: 0.85          # grasped, carried and placed
  grasp_success_rate: 0.9
