"""A whole pose library at once: ``dessin batch``.

The inputs (pose files, BVH frames) become :class:`~dessin.batch.tasks.Task`
values; :func:`dessin.batch.worker.solve` turns one into a suggestion, in a
process pool (:mod:`dessin.batch.pool`) or on a Ray cluster
(:mod:`dessin.batch.cluster`); :mod:`dessin.batch.runner` writes each result
as it arrives, skips what an earlier run finished, and
:mod:`dessin.batch.summary` tabulates them. :mod:`dessin.benchmarks.batch`
measures poses per second.

Layer: above :mod:`dessin.formats` (it reads BVH), below :mod:`dessin.commands`.
"""
