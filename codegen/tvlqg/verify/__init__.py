"""Golden models and the replay harness: compile the C and compare it bit for bit."""
