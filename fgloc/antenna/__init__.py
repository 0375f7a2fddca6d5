"""The antenna measurement (spec section 6): the test source's pose at the receiver's sample
times, in the antenna under test's frame, with its uncertainty; and the scan that gets them.

Modules::

    files      antenna.yaml, samples.csv (read), source.csv (written), strictly
    geometry   the source from the camera's pose, the AUT frame, r/theta/phi/psi, Jacobians
    source     the pose between frames (telemetry bridge, interpolated corrections) and its covariance
    run        fgloc source: the smoother's solution (run or reused) -> source.csv
"""
