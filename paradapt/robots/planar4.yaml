# A planar cable robot with rotation written for paradapt: n = 3 (x, y, th), m = 4 cables.
# Vertical plane (gravity -y), square 2 m frame centred at the origin, 0.2 m x 0.1 m platform;
# each cable runs from a frame corner to the nearest platform corner. Every anchor coordinate
# is uncertain (adapted): 8 kinematic parameters.
name: planar4
kind: xyth
gravity_m_s2: [0.0, -9.81]
platform:
  mass_kg: 1.0
  com_m: [0.0, 0.0]
  inertia_kgm2: [0.004]        # thin 0.2 m x 0.1 m plate of 1 kg about its centre
uncertain_anchors: all
cables:
  - {name: c1, anchor: [-1.0, 1.0], attachment: [-0.1, 0.05], tension_min_n: 2.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c2, anchor: [1.0, 1.0], attachment: [0.1, 0.05], tension_min_n: 2.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c3, anchor: [1.0, -1.0], attachment: [0.1, -0.05], tension_min_n: 2.0, tension_max_n: 100.0, drum_radius_m: 0.03}
  - {name: c4, anchor: [-1.0, -1.0], attachment: [-0.1, -0.05], tension_min_n: 2.0, tension_max_n: 100.0, drum_radius_m: 0.03}
home: [0.0, 0.0, 0.0]
workspace:
  lo: [-0.6, -0.6, -0.3]
  hi: [0.6, 0.6, 0.3]
