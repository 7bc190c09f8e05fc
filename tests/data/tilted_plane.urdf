<?xml version="1.0"?>
<!-- An acrobot whose joint axes are tilted 0.1 rad out of the horizontal: the plane of motion is
     not vertical (a departure from the paper's model class; gravity's in-plane part is g cos 0.1). -->
<robot name="tilted_plane">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0 0 0.5"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.001"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0 0.5"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.001"/></inertial></link>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="a"/><origin rpy="0.1 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="elbow" type="continuous"><parent link="a"/><child link="b"/><origin xyz="0 0 1"/><axis xyz="0 1 0"/></joint>
</robot>
