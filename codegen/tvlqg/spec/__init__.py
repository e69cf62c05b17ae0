"""Spec documents: read a file, detect its case, validate every field, hash; the Problem and Sensor data."""
