# paradapt lab configuration for the Kamal-ol-molk cable robot (template).
#
# Copy to /etc/paradapt/<experiment>.yaml, then replace every value marked
# "# MEASURE:" with the figure measured on your robot. The sample values are the
# paper's nominal figures and the simulated firmware's defaults: with them the file
# runs as is against the simulated drives (`paradapt run --backend sim`, or the
# simulated firmware behind --backend can / serial). SI units everywhere: m, N, A,
# N·m/A, s, Hz, bit/s.
#
# `paradapt doctor --config FILE` checks the machine against the hardware section.

hardware:
  backend: can                 # sim | can | serial
  rate_hz: 1000                # control-loop rate, Hz
  can:
    interface: socketcan       # python-can interface name
    channel: can0              # set up by deploy/can-setup.sh or deploy/systemd/80-paradapt-can.network
    bitrate: 1000000           # bit/s; 3 drives at 1 kHz do not fit in 500 kbit/s
  serial:
    port: /dev/paradapt-drives # stable name from deploy/udev/99-paradapt.rules
    baudrate: 1000000          # bit/s; 115200 cannot carry 1 kHz feedback for 3 axes
  cameras:
    left: /dev/paradapt-cam-left
    right: /dev/paradapt-cam-right
    width: 1280                # px
    height: 720                # px
    fps: 100                   # Hz
  calibration: /etc/paradapt/stereo.yaml    # written by `paradapt calibrate`; OpenCV FileStorage YAML with image_size
  loop:
    cpu: null                  # CPU to pin the 1 kHz loop thread to (the isolcpus core of deploy/README.md §3); null: leave the affinity alone
    priority: 80               # SCHED_FIFO priority of the loop, 1..98 (deploy/limits.d grants up to 95)
    spin_us: null              # µs before each deadline the loop stops sleeping and spins; null: 200 (50 when simulated drives share its CPU)
    route_workqueues: false    # true: the unbound kernel work queues (a tty's bytes) on the loop's cpu for the run; writes /sys (root), see deploy/README.md §4b

robot:
  model: kamal
  # Frame geometry (paper Fig. 2): the cable anchors form a c × d rectangle,
  # anchors of cables 1, 2 at (0, d), 3, 4 at (c, d), 5, 6 at (c, 0), 7, 8 at (0, 0).
  # The controller adapts c and d; these are its initial estimates.
  frame:
    c_m: 2.16                  # MEASURE: horizontal distance between the anchor columns, m (tape, ±2 mm)
    d_m: 1.80                  # MEASURE: vertical distance between the anchor rows, m (tape, ±2 mm)
  end_effector_mass_kg: 0.25   # MEASURE: end-effector mass with marker and pen, kg (scale); adapted online
  # Homing pose: where the end-effector is held when the encoders are zeroed.
  # The actuator lengths there set the encoders' initial lengths:
  # q1 = l1 + 2 l3, q2 = l1 + 2 l7, q3 = 2 l5 (actuator 1 winds cables 1, 3, 4;
  # 2 winds 2, 7, 8; 3 winds 5, 6), with l1 = |X - (0, d)|, l3 = |X - (c, d)|,
  # l5 = |X - (c, 0)|, l7 = |X|.
  home:
    x_m: 0.80                  # MEASURE: homing pose x from anchor (0, 0), m
    y_m: 0.82                  # MEASURE: homing pose y from anchor (0, 0), m
  drives:                      # one entry per actuator, in actuator order 1, 2, 3
    - node_id: 1               # CAN node id / serial address (drive index + 1)
      drum_radius_m: 0.030     # MEASURE: drum radius at the cable's mid-layer, m (calliper; or cable paid out per turn / 2π)
      torque_constant_nm_per_a: 0.30   # MEASURE: torque constant at the drum incl. gearbox, N·m/A (data sheet, check with a spring scale)
      current_limit_a: 8.0     # MEASURE: drive current limit, A (80 N × r / k_t; not above the motor's rating)
      home_length_m: 4.6177    # MEASURE: actuator 1 length at the homing pose, l1 + 2 l3, m
    - node_id: 2
      drum_radius_m: 0.030     # MEASURE: drum radius of actuator 2, m
      torque_constant_nm_per_a: 0.30   # MEASURE: torque constant of actuator 2, N·m/A
      current_limit_a: 8.0     # MEASURE: current limit of drive 2, A
      home_length_m: 3.5563    # MEASURE: actuator 2 length at the homing pose, l1 + 2 l7, m
    - node_id: 3
      drum_radius_m: 0.030     # MEASURE: drum radius of actuator 3, m
      torque_constant_nm_per_a: 0.30   # MEASURE: torque constant of actuator 3, N·m/A
      current_limit_a: 8.0     # MEASURE: current limit of drive 3, A
      home_length_m: 3.1762    # MEASURE: actuator 3 length at the homing pose, 2 l5, m
  encoder_counts_per_rev: 120000   # MEASURE: encoder counts per drum turn (30 000 ppr × 4 quadrature)
  tension_min_n: 2.0           # keep every cable taut, N
  tension_max_n: 80.0          # 24.4 kg·cm on a 3 cm drum, N
  watchdog_timeout_s: 0.020    # MEASURE: drive watchdog, s (drive zeroes its current after this long without a command; 0.002..1.0)
  cameras:                     # for deploy/udev/99-paradapt.rules (ATTRS{serial} / ENV{ID_SERIAL_SHORT})
    left_serial: "CAM-LEFT-SERIAL"     # MEASURE: udevadm info -q property -n /dev/video0 | grep ID_SERIAL_SHORT
    right_serial: "CAM-RIGHT-SERIAL"   # MEASURE: same for the right camera
  serial_adapter_serial: "FTDI-SERIAL" # MEASURE: udevadm info -a -n /dev/ttyUSB0 | grep '{serial}' (serial backend only)
