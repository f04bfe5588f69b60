"""Logging: the MCAP episode writer in Foxglove's well-known schemas (``writer``) and its reader
(``reader``), used by ``sim.inspect``."""
