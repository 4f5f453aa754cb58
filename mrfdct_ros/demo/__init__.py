"""The paper's study end to end on the simulated bench (`make demo`), and the node setups."""
