<?xml version="1.0"?>
<!-- A valid acrobot whose elbow axis points the other way (-y): the paper's x2 = -q2. -->
<robot name="flipped_elbow">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0 0 0.4"/><mass value="1.5"/><inertia ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.001"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0 0.7"/><mass value="0.8"/><inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.001"/></inertial></link>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/><dynamics damping="0.02"/></joint>
  <joint name="elbow" type="continuous"><parent link="a"/><child link="b"/><origin xyz="0 0 1.1"/><axis xyz="0 -1 0"/><dynamics damping="0.03"/></joint>
  <transmission type="SimpleTransmission" name="t"><actuator name="elbow"/><joint name="elbow"/><mechanicalReduction>1</mechanicalReduction></transmission>
</robot>
