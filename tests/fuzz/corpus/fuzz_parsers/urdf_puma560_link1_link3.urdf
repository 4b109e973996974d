<?xml version="1.0"?>
<!-- PUMA 560 (Armstrong, Khatib, Burdick 1986 via Corke RTB mdl_puma560akb.m), generated from the
     modified-DH description of host_sim/design/robots/puma560.json with URDF link frames that are NOT
     the DH frames (rotated, shifted along the axes, rotated inertial frames), a fixed pedestal between
     base_link and joint 1 and a fixed massless sensor frame off the chain. Drives are not in URDF. -->
<robot name="puma560_urdf">
  <link name="base_link"/>
  <link name="pedestal"><inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="20"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="pedestal_fixed" type="fixed"><parent link="base_link"/><child link="pedestal"/><origin xyz="0.0 0.0 0.12" rpy="0.0 -0.0 0.4"/></joint>
  <link name="link1">
    <inertial><origin xyz="0.0 0.1 -6.123233995736766e-18" rpy="0.0 0.0 0.2"/><mass value="1.0"/>
      <inertia ixx="0.35" ixy="1.3877787807814457e-17" ixz="0.0" iyy="0.35" iyz="0.0" izz="0.35"/></inertial>
  </link>
  <joint name="joint1" type="revolute"><parent link="pedestal"/><child link="link1"/>
    <origin xyz="0.0 0.0 -0.01999999999999999" rpy="-1.5707963267948966 -0.0 -0.4"/><axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="97.6" velocity="2.0"/></joint>
  <link name="link2">
    <inertial><origin xyz="-0.03399999999999997 0.006 0.068" rpy="0.09999999999999999 0.2 0.3"/><mass value="17.4"/>
      <inertia ixx="0.5215986947589456" ixy="0.0037952055897658155" ixz="0.07939876006122776" iyy="0.5213632738792371" iyz="-0.03849411676672336" izz="0.1500380313618174"/></inertial>
  </link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.0 0.1 0.1935" rpy="0.0 1.5707963267948966 0.0"/><axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" effort="186.4" velocity="2.0"/></joint>
  <link name="link3">
    <inertial><origin xyz="-0.045095238106638375 0.0535389531099142 0.006000000000000008" rpy="0.5 0.0 0.0"/><mass value="4.8"/>
      <inertia ixx="0.04379662107258145" ixy="0.02313376108908676" ixz="-0.012638031282419493" iyy="0.04189687119801069" iyz="0.013167599277552337" izz="0.05880650772940786"/></inertial>
  </link>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/>
    <origin xyz="0.023400000000000032 0.0 0.4318" rpy="1.5707963267948966 -0.8707963267948967 1.5707963267948966"/><axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" effort="89.4" velocity="2.0"/></joint>
  <link name="link4">
    <inertial><origin xyz="-0.007398948503864367 -0.0051716505706132015 -0.016718540349343898" rpy="0.0 -0.3 0.0"/><mass value="0.82"/>
      <inertia ixx="0.001600249679469175" ixy="-8.60209663726667e-05" ixz="-0.00022929318144584607" iyy="0.001762955720741657" iyz="-9.874337622197267e-05" izz="0.001536794599789168"/></inertial>
  </link>
  <joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/>
    <origin xyz="-0.29453697674451906 0.3181755322619868 0.020000000000000004" rpy="-0.6176925700841261 0.9629087679104167 1.4502651162754756"/><axis xyz="0.3894183423086505 0.2721921352954314 0.879923176281257"/>
    <limit lower="-1.9198621771937625" upper="2.9670597283903604" effort="24.2" velocity="4.0"/></joint>
  <link name="link5">
    <inertial><origin xyz="1.8369701987210296e-18 -1.124819836996393e-34 -0.03" rpy="-1.0 0.4 2.0"/><mass value="0.34"/>
      <inertia ixx="0.00031516466453264174" ixy="3.0181716813358258e-05" ixz="-1.9379457502078368e-05" iyy="0.0003600696459747576" iyz="-3.8570276122181264e-05" izz="0.00032476568949260084"/></inertial>
  </link>
  <joint name="joint5" type="revolute"><parent link="link4"/><child link="link5"/>
    <origin xyz="0.02462569010762618 0.009923277051799016 -0.013967961886989849" rpy="2.9410998503748726 -1.0757004815747644 0.6100350387978732"/><axis xyz="0.0 0.0 1.0"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="20.1" velocity="4.0"/></joint>
  <link name="link6">
    <inertial><origin xyz="0.04069432171184706 -0.010390966288689959 2.5717582782094407e-18" rpy="0.0 0.0 1.3"/><mass value="0.09"/>
      <inertia ixx="0.00014995243326503034" ixy="2.286936433830972e-06" ixz="-1.4006475619332644e-22" iyy="4.0047566734969634e-05" iyz="6.734100926596934e-21" izz="0.00015"/></inertial>
  </link>
  <joint name="joint6" type="revolute"><parent link="link5"/><child link="link6"/>
    <origin xyz="-0.010000000000000007 6.123233995736771e-19 -0.03" rpy="1.5707963267948966 -0.25000000000000006 0.0"/><axis xyz="0.9689124217106447 -0.24740395925452294 0.0"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916" effort="21.3" velocity="4.0"/></joint>
  <link name="wrist_camera"/>
  <joint name="camera_fixed" type="fixed"><parent link="link4"/><child link="wrist_camera"/><origin xyz="0.05 0 0.02" rpy="0 0.5 0"/></joint>
  <link name="tool0"/>
  <joint name="flange" type="fixed"><parent link="link6"/><child link="tool0"/><origin xyz="0 0 0.056" rpy="0 0 0"/></joint>
</robot>
