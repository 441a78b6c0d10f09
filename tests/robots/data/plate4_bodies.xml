<?xml version="1.0" encoding="utf-8"?>
<!-- A planar 4-cable robot written for paradapt tests in CASPR SCDM layout -->
<bodies_system>
  <links>
    <link_rigid num="1" name="Plate">
      <joint type="PLANAR_XY" q_initial="0.1 0.0 0.05" q_min="-0.8 -0.8 -0.5" q_max="0.8 0.8 0.5"/>
      <physical>
        <mass>2</mass>
        <com_location>0.0 0.0 0.0</com_location>
        <end_location>0 0 0</end_location>
        <inertia ref="com">
          <Ixx>0</Ixx>
          <Iyy>0</Iyy>
          <Izz>0.02</Izz>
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
