"""Metrics of DESIGN §3: Col, grouped P/R/F1, KL, calibration, bootstrap intervals."""
