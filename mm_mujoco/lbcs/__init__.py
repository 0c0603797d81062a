"""The paper's mathematics as pure functions: kinematics (eqs 3–4), avoidance functions, L and ∇L,
the Theorem 1 controller. Shared unchanged by every backend."""
