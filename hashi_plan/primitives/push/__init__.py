"""The push: one sock moves the item across the support (``problem.py``, ``solve.py``)."""
