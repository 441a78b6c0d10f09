# The Kamal-ol-molk (paper section IV-A) in the description format: a planar point mass
# on 8 cables wound by 3 actuators (the parallelograms: actuator 1 winds cables 1, 3, 4;
# actuator 2 cables 2, 7, 8; actuator 3 cables 5, 6). The frame width c and height d are
# the uncertain parameters, shared by the anchors that lie on them.
# tests/robots/test_kamal_format.py holds the derived model equal to control/robots/kamal.py
# to 1e-12 (lengths, Jᵀ regressor at the same cable lengths, dynamics and its regressor).
name: kamal-described
kind: xy
gravity_m_s2: [0.0, -9.81]
platform:
  mass_kg: 0.25
parameters:
  c: {nominal: 2.16}
  d: {nominal: 1.8}
cables:
  - {name: l1, anchor: [0.0, d], actuator: a1, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l2, anchor: [0.0, d], actuator: a2, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l3, anchor: [c, d], actuator: a1, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l4, anchor: [c, d], actuator: a1, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l5, anchor: [c, 0.0], actuator: a3, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l6, anchor: [c, 0.0], actuator: a3, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l7, anchor: [0.0, 0.0], actuator: a2, tension_max_n: 80.0, drum_radius_m: 0.03}
  - {name: l8, anchor: [0.0, 0.0], actuator: a2, tension_max_n: 80.0, drum_radius_m: 0.03}
home: [0.8, 0.82]
workspace:
  lo: [0.1, 0.1]
  hi: [2.06, 1.7]
