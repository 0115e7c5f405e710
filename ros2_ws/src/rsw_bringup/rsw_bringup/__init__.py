"""Launcher, recorder, process host, inspection tools and benchmarks of rsw."""
