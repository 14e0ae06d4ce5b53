# The reference cell: a 6-DoF arm picks a 22 mm flanged brass bushing from a tray and places it
# on the table. `make demo` runs this scenario. Units: metres, radians, seconds, kg, N.
name: brass_bushing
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
  urdf: ../sim/robots/simrig_arm/simrig_arm.urdf   # relative to this file; any URDF works
  ee_link: tcp
  home: [0.0, 0.267, 1.836, 0.0, 1.039, 0.0]       # tool pointing down above the tray
  gripper:
    joints: [finger_left_joint, finger_right_joint]
    max_force: 10.0         # N per finger (the part needs 0.24 N at μ = 1)
    speed: 0.05             # m/s
    open_position: 0.02     # m per finger (40 mm opening)
  control:
    position: {stiffness: 3000.0, damping: 150.0}
    compliant: {damping: 2.0, gravity_compensation: exact}

part:
  model: ../sim/parts/brass_bushing/part.yaml
  teach_placement: {offset_xy: [0.0, 0.0], yaw: 0.0}

teaching:
  record_rate_hz: 100
  settle_time: 0.3
  hand: {stiffness: 800.0, damping: 60.0, max_force: 40.0, max_torque: 4.0}
  tremor: {amplitude: 0.0005, frequency_hz: 8.0}
  waypoints:
    - {subtask: approach, frame: part,  position: [0.0, 0.0, 0.10],   duration: 2.0}
    - {subtask: grasp,    frame: part,  position: [0.0, 0.0, 0.024],  duration: 1.5, gripper: close, dwell: 0.5}
    - {subtask: lift,     frame: part,  position: [0.0, 0.0, 0.12],   duration: 1.5}
    - {subtask: transfer, frame: place, position: [0.0, 0.0, 0.12],   duration: 2.5}
    - {subtask: place,    frame: place, position: [0.0, 0.0, 0.0255], duration: 1.5, gripper: open, dwell: 0.5}
    - {subtask: retreat,  frame: place, position: [0.0, 0.0, 0.12],   duration: 1.5}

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
  blur_px: [0.0, 0.8]       # Gaussian σ: a lens's softness and a path tracer's filter, not a rasteriser's hard edges

training:
  input_size: 128
  epochs: 60                # 400 + 90 path-traced images an epoch: 1.22x the time of the 400 alone (BENCHMARKS.md)
  mix_in:                   # path-traced frames (scripts/pathtrace-training.sh): trained on, never held out
    - ../sim/parts/brass_bushing/pathtraced/table
    - ../sim/parts/brass_bushing/pathtraced/white

trials:
  count: 50
  offset_range: [0.04, 0.04]   # m, uniform about the tray centre
  yaw_range: 3.141592653589793
  pose_hypotheses: 8           # keypoint-subset poses refined per shot (0: ~20 ms faster, less accurate)

pass_criteria:                # every criterion must hold; a run that places nothing fails
  success_rate: 0.85          # grasped, carried and placed
  grasp_success_rate: 0.9
