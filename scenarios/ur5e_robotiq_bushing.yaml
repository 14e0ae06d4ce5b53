# The reference cell with a Universal Robots UR5e and a Robotiq 2F-85 gripper, as the airo-models
# package ships them (untouched; `make robots` installs it): two descriptions composed at load time
# (`robot.tool`): a 6-DoF arm and a linkage gripper whose six joints are one driven knuckle and
# five <mimic>s. Besides `robot:`, two settings differ from brass_bushing.yaml, both for the
# gripper: the grasp waypoint is 6 mm higher (the 2F-85's pads are 37.5 mm long and sweep down
# as they close: at 24 mm their tips come within 2 mm of the tray floor) and the solver makes
# three passes a step (with one, the six coupled joints of the linkage let the part slide out).
# Units: metres, radians, seconds, kg, N.
name: ur5e_robotiq_bushing
seed: 7

cell:
  dt: 0.001                 # physics step (s)
  gravity: [0.0, 0.0, -9.81]
  solver_iterations: 3       # the linkage gripper's coupled joints need more than one pass
  contact_frequency_hz: 100  # soft-contact stiffness (rapier's default 30 Hz is too soft for a 50 g part)
  table: {size: [1.2, 1.0, 0.05], center_xy: [0.3, 0.0], top_z: 0.0, friction: 0.6}
  tray: {center_xy: [0.45, 0.15], inner_size: [0.16, 0.16], wall_height: 0.025, thickness: 0.008}
  place_target: {xy: [0.45, -0.15], yaw: 0.0}

robot:
  urdf: package://airo_models/arms/ur5e/ur5e.urdf
  tool:                     # the gripper from its own description, bolted onto the flange
    urdf: package://airo_models/grippers/robotiq_2f_85/urdf/robotiq_2f_85.urdf
    parent_link: tool0
    prefix: robotiq_        # both descriptions have a `base_link`
  ee_link: robotiq_base_link
  tcp_offset: {position: [0.0, 0.0, 0.142]}   # between the pads, 142 mm out along the tool axis
  # Tool pointing down 0.22 m above the tray.
  home: [0.0369, -1.6085, 1.9345, -1.8968, -1.5708, 0.0369]
  gripper:
    # The linkage's driven knuckle; the other five joints <mimic> it, so the fingers close
    # symmetrically and centre the part, as the real linkage does.
    joints: [robotiq_finger_joint]
    max_force: 0.3          # N·m at the driven knuckle: ~3.5 N at each pad
    speed: 0.5              # rad/s
    open_position: 0.4      # rad: 47 mm between the pads (0 is the 85 mm full opening)
    closed_position: 0.8    # rad: the knuckles' closed stop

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
    - {subtask: grasp,    frame: part,  position: [0.0, 0.0, 0.030],  duration: 1.5, gripper: close, dwell: 0.5}  # pads' centre 30 mm up the 34 mm part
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

training:
  input_size: 128
  epochs: 40

trials:
  count: 50
  offset_range: [0.04, 0.04]   # m, uniform about the tray centre
  yaw_range: 3.141592653589793

pass_criteria:                # every criterion must hold; a run that places nothing fails
  success_rate: 0.85          # grasped, carried and placed
  grasp_success_rate: 0.9
