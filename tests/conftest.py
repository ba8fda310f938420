"""Hypothesis profiles: the property tests draw the same examples on every run (the
default, so that a commit's test verdict is reproducible), or new ones with
``python -m pytest --hypothesis-profile=explore``."""

from hypothesis import settings

settings.register_profile("reproducible", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("reproducible")
