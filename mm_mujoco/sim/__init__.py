"""MuJoCo physics: the MJCF builder, the platforms, the compiled closed loop and its recording."""
