"""Sensing: the Halton ray pattern (``halton``), MuJoCo ray casting on the CPU (``rays``) and batched
on an accelerator through MJX (``mjx``)."""
