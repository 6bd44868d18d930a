"""Static equilibrium of a posed body: contact constraints, contact forces,
generalized joint torques, and the batched solvers behind them."""
