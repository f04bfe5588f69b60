"""Sensor -> vehicle -> closed loop -> log -> evaluation layer."""
