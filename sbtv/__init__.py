"""sbtv: performance envelopes (g-g diagrams) and steering-system ratings from QSS vehicle NLPs."""

__version__ = "0.1.0"
