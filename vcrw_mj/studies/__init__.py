"""Studies built on the engines: sweeps (with their store, plot and executors), the
cross-validation, the paper's figures and the demo."""
