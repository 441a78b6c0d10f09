"""paradapt.sim_backend: the simulated robot behind the HAL roles.

A real backend, not a test mock (like python-can's ``virtual`` interface or
ros2_control's ``mock_components``): the plant integrated with the robot's *true*
parameters, sensor models (quantised encoders, a noisy 100 fps camera with latency),
simulated drive firmware speaking :mod:`firmware_bridge`, and a simulated stereo
camera for :mod:`vision`.

The plant is the robot as built (``paradapt.asbuilt``: its parameters drawn off the
description, the encoders homed to measured lengths) and, when the scenario's ``plant``
section turns them on, has elastic cables, drum inertia, drive-train friction, the
drive's torque lag and quantisation, end-effector friction, external wrenches and a
payload change (:mod:`sim_backend.effects`).

What it does not model: cable sag and mass; pulley friction and winding radius
changes; motor electrical dynamics beyond the torque loop's first-order lag; camera
rolling shutter and motion blur beyond the blur option; CAN arbitration, bandwidth and
error frames other than injected ones.
"""
