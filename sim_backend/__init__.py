"""paradapt.sim_backend: the simulated robot behind the HAL roles.

A real backend, not a test mock (like python-can's ``virtual`` interface or
ros2_control's ``mock_components``): the plant integrated with the robot's *true*
parameters, sensor models (quantised encoders, a noisy 100 fps camera with latency),
simulated drive firmware speaking :mod:`firmware_bridge`, and a simulated stereo
camera for :mod:`vision`.

What it does not model: cable elasticity, sag and mass; pulley friction and winding
radius changes; motor electrical dynamics (a tension command is applied at once);
camera rolling shutter and motion blur beyond the blur option; CAN arbitration,
bandwidth and error frames other than injected ones.
"""
