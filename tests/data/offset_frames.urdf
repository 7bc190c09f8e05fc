<?xml version="1.0"?>
<!-- A valid acrobot drawn horizontally at zero: link 1 along +x, the elbow frame turned 0.3 rad
     about the axis, link 2's centre of mass off the elbow frame's axes, revolute joints with
     wide limits, and offsets along the joint axis. Every offset is a convention, not a departure. -->
<robot name="offset_frames">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.45 0.05 0"/><mass value="1.2"/><inertia ixx="0.01" ixy="0.002" ixz="0" iyy="0.09" iyz="0.001" izz="0.09"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.8 0 0.2"/><mass value="0.7"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.15"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0.2 0"/><axis xyz="0 1 0"/><limit lower="-100" upper="100" effort="100" velocity="100"/></joint>
  <joint name="elbow" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.9 0.1 0" rpy="0 0.3 0"/><axis xyz="0 1 0"/><limit lower="-100" upper="100" effort="100" velocity="100"/></joint>
  <transmission type="SimpleTransmission" name="t"><actuator name="elbow"/><joint name="elbow"/><mechanicalReduction>1</mechanicalReduction></transmission>
</robot>
