"""The benchmarks, in one place: each prints a table and writes JSON; none is a test.

``optimizer`` (``dessin bench``), ``doll`` (``dessin bench-doll``), ``startup``
(``dessin bench-startup``), ``batch`` (``dessin bench-batch``), ``render`` and
``posing`` (``python -m dessin.benchmarks.render``, ``.posing``), ``bus`` (the
simulated bus over a pty, ``python -m dessin.benchmarks.bus``) and ``evaluate``
(one objective evaluation, ``python -m dessin.benchmarks.evaluate``). They sit
above everything they measure and below the commands.
"""
