"""Benchmarks run by ``paradapt bench``: each module here with a ``run(quick: bool) -> dict``
contributes its section (module name -> returned dict) to the JSON report. Timing
lives here, never in tests; every figure is reported beside a baseline measured in
the same run where one exists.
"""
