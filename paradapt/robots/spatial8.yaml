# A spatial fully constrained cable robot written for paradapt: n = 6 task coordinates
# (position + rotation vector about home), m = 8 cables. Frame: a 2 m cube (anchors at its
# corners, z up, floor at z = 0); platform: a 0.3 m cube, each cable from a frame corner
# to a platform corner chosen for wrench closure at home. Every anchor coordinate is
# uncertain (adapted): 24 kinematic parameters.
name: spatial8
kind: xyz
gravity_m_s2: [0.0, 0.0, -9.81]
platform:
  mass_kg: 2.0
  com_m: [0.0, 0.0, 0.0]
  inertia_kgm2: [0.03, 0.03, 0.03, 0.0, 0.0, 0.0]  # solid 0.3 m cube of 2 kg
uncertain_anchors: all
cables:
  - {name: c1, anchor: [-1.0, -1.0, 0.0], attachment: [0.15, -0.15, -0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c2, anchor: [-1.0, -1.0, 2.0], attachment: [0.15, -0.15, 0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c3, anchor: [-1.0, 1.0, 0.0], attachment: [0.15, 0.15, 0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c4, anchor: [-1.0, 1.0, 2.0], attachment: [0.15, 0.15, -0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c5, anchor: [1.0, -1.0, 0.0], attachment: [-0.15, -0.15, 0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c6, anchor: [1.0, -1.0, 2.0], attachment: [-0.15, -0.15, -0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c7, anchor: [1.0, 1.0, 0.0], attachment: [-0.15, 0.15, -0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c8, anchor: [1.0, 1.0, 2.0], attachment: [-0.15, 0.15, 0.15], tension_min_n: 5.0, tension_max_n: 100.0, drum_radius_m: 0.03}
home: [0.0, 0.0, 1.0]
home_orientation_rad: [0.0, 0.0, 0.0]
workspace:
  lo: [-0.5, -0.5, 0.5, -0.35, -0.35, -0.35]
  hi: [0.5, 0.5, 1.5, 0.35, 0.35, 0.35]
