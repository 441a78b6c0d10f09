"""paradapt.control: the pure mathematics of the controller.

Nothing in this package does I/O, starts a thread or reads a clock: every call
receives the time ``t`` (s) and the period ``dt`` (s) it needs, and controller
state is an explicit value, so a simulated run replays bit for bit.
"""
