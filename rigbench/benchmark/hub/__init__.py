"""The benchmark hub: outside models' inputs and predictions (docs/benchmark.md).

``exporting`` and ``inputs`` write and read the ``export-inputs`` files and
their index; ``predictions`` and ``readers`` read each peer's native output
into one ``Prediction``; ``naming`` matches prediction files to assets and
``frames`` maps a prediction's frame to rigbench's normalized one. Scoring
(``rigbench.benchmark.scoring``) consumes them; nothing here scores.
"""
