<?xml version="1.0"?>
<!-- Calibrated controller model written by jointlab calibrate calibrate_iiwa14: exact: logged q, q̇; MuJoCo qacc. Kinematics and gear ratios as in the source URDF. -->
<robot name="iiwa14">
  <link name="base">
    <inertial>
      <origin xyz="-0.1 0.0 0.07" rpy="0 0 0" />
      <mass value="5.0" />
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03" />
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 -0.049317026516 0.197268106084" rpy="0 0 0" />
      <mass value="5.85952824731" />
      <inertia ixx="0.0674249898109" ixy="0.0" ixz="0.0" iyy="0.0668175574708" iyz="0.0" izz="0.0228018514569" />
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base" />
    <child link="link1" />
    <origin xyz="0.0 0.0 0.1575" rpy="0.0 0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.96706" upper="2.96706" effort="320.0" velocity="1.4835298641951802" />
    <dynamics damping="1.6" friction="0" />
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.000267752622529 0.0912048617761 0.0510127630276" rpy="0 0 0" />
      <mass value="7.11477629511" />
      <inertia ixx="0.0633153855941" ixy="6.13502582515e-05" ixz="1.71693138489e-05" iyy="0.0880424356317" iyz="0.0173669935751" izz="0.0356150420312" />
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1" />
    <child link="link2" />
    <origin xyz="0.0 0.0 0.2025" rpy="1.5707963267948963 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-2.0944" upper="2.0944" effort="320.0" velocity="1.4835298641951802" />
    <dynamics damping="1.6" friction="0" />
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.0276709559864 0.165925912737" rpy="0 0 0" />
      <mass value="3.71907717081" />
      <inertia ixx="0.0920700012706" ixy="0.0" ixz="0.0" iyy="0.094930470657" iyz="0.00387580982636" izz="0.00353953061428" />
    </inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2" />
    <child link="link3" />
    <origin xyz="0.0 0.2045 0.0" rpy="1.5707963267948963 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-2.96706" upper="2.96706" effort="176.0" velocity="1.7453292519943295" />
    <dynamics damping="0.88" friction="0" />
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 0.132935950384 0.0365106869724" rpy="0 0 0" />
      <mass value="3.20208767501" />
      <inertia ixx="0.0212239827279" ixy="0.0" ixz="0.0" iyy="0.0205403598827" iyz="0.00756859789099" izz="0.00608362284485" />
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="link3" />
    <child link="link4" />
    <origin xyz="0.0 0.0 0.2155" rpy="1.5707963267948963 0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.0944" upper="2.0944" effort="176.0" velocity="1.3089969389957472" />
    <dynamics damping="0.88" friction="0" />
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="9.91680435853e-05 0.0258657040197 0.11906491399" rpy="0 0 0" />
      <mass value="3.52936283603" />
      <inertia ixx="0.0189219404841" ixy="1.70299549458e-06" ixz="1.50727205753e-05" iyy="0.0203402491309" iyz="0.0014497436048" izz="0.00177169193399" />
    </inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="link4" />
    <child link="link5" />
    <origin xyz="0.0 0.1845 0.0" rpy="1.5707963267948963 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-2.96706" upper="2.96706" effort="110.0" velocity="2.2689280275926285" />
    <dynamics damping="0.55" friction="0" />
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.0 0.0165761658061 0.0150327416061" rpy="0 0 0" />
      <mass value="1.23127603605" />
      <inertia ixx="0.00563361180711" ixy="0.0" ixz="0.0" iyy="0.00632258249986" iyz="0.000306383786534" izz="0.00271102930666" />
    </inertial>
  </link>
  <joint name="j6" type="revolute">
    <parent link="link5" />
    <child link="link6" />
    <origin xyz="0.0 0.0 0.2155" rpy="1.5707963267948963 0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.0944" upper="2.0944" effort="40.0" velocity="2.356194490192345" />
    <dynamics damping="0.2" friction="0" />
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0.0 0.0 0.0332438302744" rpy="0 0 0" />
      <mass value="0.89169072881" />
      <inertia ixx="0.00215446411427" ixy="0.0" ixz="0.0" iyy="0.00215446411427" iyz="0.0" izz="0.00100000000002" />
    </inertial>
  </link>
  <joint name="j7" type="revolute">
    <parent link="link6" />
    <child link="link7" />
    <origin xyz="0.0 0.081 0.0" rpy="1.5707963267948963 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-3.05433" upper="3.05433" effort="40.0" velocity="2.356194490192345" />
    <dynamics damping="0.2" friction="0" />
  </joint>
  <link name="tip" />
  <joint name="tip_fixed" type="fixed">
    <parent link="link7" />
    <child link="tip" />
    <origin xyz="0.0 0.0 0.045" rpy="0 0 0" />
  </joint>
  <transmission name="drive1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m1">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>5.66982427441e-05</rotorInertia>
    </actuator>
  </transmission>
  <transmission name="drive2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j2">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m2">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>5.80686730779e-05</rotorInertia>
    </actuator>
  </transmission>
  <transmission name="drive3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j3">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m3">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>3e-05</rotorInertia>
    </actuator>
  </transmission>
  <transmission name="drive4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j4">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m4">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>3e-05</rotorInertia>
    </actuator>
  </transmission>
  <transmission name="drive5">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j5">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m5">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>2e-05</rotorInertia>
    </actuator>
  </transmission>
  <transmission name="drive6">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j6">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m6">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>1e-05</rotorInertia>
    </actuator>
  </transmission>
  <transmission name="drive7">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j7">
      <hardwareInterface>EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="m7">
      <mechanicalReduction>160.0</mechanicalReduction>
      <rotorInertia>1e-05</rotorInertia>
    </actuator>
  </transmission>
</robot>
