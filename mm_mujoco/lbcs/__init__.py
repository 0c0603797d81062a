"""The paper's mathematics as pure functions (kinematics, avoidance functions, L, the controller)."""
