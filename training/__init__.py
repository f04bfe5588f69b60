"""Training: datasets from geodesic fields, FFN training, DAgger for the RNN, export."""
