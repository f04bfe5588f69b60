"""Evaluation: flying a run config (``flight``), resumable CSV evaluations (``runner``), statistics
(``stats``) and the report's tables and plots (``report``). The CLIs ``sim.run``, ``sim.evaluate`` and
``sim.report`` are thin wrappers over these modules."""
