"""Two tiny FMUs whose closed loop has a closed-form answer, for testing the master."""
