"""ODE against MuJoCo: metrics, the typed fidelity result (measure), and its report (render)."""
