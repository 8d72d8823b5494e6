"""The fair filter comparison behind ``bench/filters.py``, split by job.

``context`` holds what one run shares (the input vectorizer, the data folder, the cases), passed to every
function explicitly; ``data`` builds the cases, ``scoring`` runs a filter on them and scores it, ``search``
tunes a filter on TRAIN, ``statistics`` and ``comparisons`` derive the run's summaries, ``peers`` times the
filters and checks them against their PyPI counterparts, ``run`` puts one run together and ``report`` turns
it into the printed table, the JSON and the generated docs page. The protocol is in ``bench/filters.py``'s
docstring.
"""
