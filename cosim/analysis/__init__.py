"""What runs mean: one run with its summary, metrics, the plain closed-loop oracle and
the solve_ivp reference, comparisons, figures, the report and the benchmark."""
