"""Golden models: numpy twins of every C runtime (controller, estimator, schedule, LDL'), fed the
same rounded tables, so the C must match them bit for bit."""
