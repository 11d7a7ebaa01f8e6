"""Poses for scans that come without them: KISS-ICP odometry (the optional extra
``panomap[odometry]``), the scans it reads, and the pose-error metrics it is measured by."""
