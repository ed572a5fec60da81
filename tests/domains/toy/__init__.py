"""A toy fourth domain, ``walk``, in a package of its own: hintrl finds it only through the
entry points of a distribution made for it (``tests/domains/test_toy_domain.py``)."""
