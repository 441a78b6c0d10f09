<?xml version="1.0" encoding="utf-8"?>
<!-- KNTU planar cable robot as modelled in CASPR (SCDM/planar_manipulators/KNTU_planar); values transcribed for paradapt tests -->
<bodies_system>
  <links>
    <link_rigid num="1" name="platform">
      <joint type="PLANAR_XY" q_initial="0 0 0" q_min="-1 -1 -3.1416" q_max="1 1 3.1416"/>
      <physical>
        <mass>5</mass>
        <com_location>0 0 0</com_location>
        <end_location>0 0 0</end_location>
        <inertia ref="com">
          <Ixx>0</Ixx>
          <Iyy>0</Iyy>
          <Izz>0.1</Izz>
          <Ixy>0</Ixy>
          <Ixz>0</Ixz>
          <Iyz>0</Iyz>
        </inertia>
      </physical>
      <parent>
        <num>0</num>
        <location>0 0 0</location>
      </parent>
    </link_rigid>
  </links>
</bodies_system>
