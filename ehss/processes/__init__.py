"""Layer 0, processes: SIGTERM as Ctrl-C, the process pool that runs independent simulations."""
