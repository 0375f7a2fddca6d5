"""The antenna measurement (spec section 6): the test source's pose at the receiver's sample
times, in the antenna under test's frame, with its uncertainty; and the scan that gets them.

Modules::

    files      antenna.yaml, samples.csv, source.csv, read and written strictly
    geometry   the source from the camera's pose, the AUT frame, r/theta/phi/psi, Jacobians
    source     the pose between frames (telemetry bridge, interpolated corrections) and its covariance
    run        fgloc source: the smoother's solution (run or reused) -> source.csv
    mission    QGC WPL 110 missions (pymavlink mavwp) in WGS-84 and back to L
    scan       fgloc plan scan: E/H cuts, raster, the coverage along the path, its picture
    simulate   fgloc simulate --mission: the antenna files and the true source around a simulated flight
    plots      the report's antenna figures
"""
