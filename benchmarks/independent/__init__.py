"""A calibrated independent search for the best forcing of the lengthening pendulum.

It shares no code with ``ocp`` or ``models`` (numpy, scipy and CasADi only) so that it can
hold the project's pipeline to account: its own problem data (:mod:`.problem`), its own
multiple-shooting transcription and switching-time polish (:mod:`.nlp`), its own starts and
basin hopping (:mod:`.search`) and its own DOP853 check (:mod:`.check`). The pipeline never
imports it; ``benchmarks/bench_independent.py`` runs it beside ``ocp.solve``.
"""
