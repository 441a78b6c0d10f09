<?xml version="1.0" encoding="utf-8"?>
<!-- spatial_manipulators/Swinburne/Swinburne: numbers transcribed from github darwinlau/CASPR, data/model_config/models/SCDM/spatial_manipulators/Swinburne/Swinburne_bodies.xml, for paradapt tests -->
<bodies_system>
  <links>
    <link_rigid num="1" name="platform">
      <joint type="SPATIAL_EULER_XYZ" q_initial="2 2 1 0 0 0" q_min="0.0 0.0 0.0 -3.1416 -3.1416 -3.1416" q_max="3.8 5.3 2.8 3.1416 3.1416 3.1416"/>
      <physical>
        <mass>10</mass>
        <com_location>0.0 0.0 0.0</com_location>
        <end_location>0 0 0</end_location>
        <inertia ref="com">
          <Ixx>10.0</Ixx>
          <Iyy>10.0</Iyy>
          <Izz>10.0</Izz>
          <Ixy>0.0</Ixy>
          <Ixz>0.0</Ixz>
          <Iyz>0.0</Iyz>
        </inertia>
      </physical>
      <parent>
        <num>0</num>
        <location>0 0 0</location>
      </parent>
    </link_rigid>
  </links>
</bodies_system>
