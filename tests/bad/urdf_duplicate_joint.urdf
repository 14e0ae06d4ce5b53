<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><box size="0.05 0.05 0.2"/></geometry></visual>
    <collision><geometry><cylinder radius="0.03" length="0.2"/></geometry></collision></link>
  <link name="tcp"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="j2" type="fixed"><parent link="arm"/><child link="tcp"/><origin xyz="0 0 0.2"/></joint>
  <joint name="j1" type="fixed"><parent link="arm"/><child link="tcp"/></joint>
</robot>
