"""Hypothesis profiles: the property tests draw the same examples on every run (the
default, so that a commit's test verdict is reproducible), or new ones with
``python -m pytest --hypothesis-profile=explore``."""

import os

from hypothesis import settings

settings.register_profile("reproducible", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("reproducible")


# The suite judges the virtual machine's numbers: it neither reads the user's compiled
# structures nor starts background compiles (which would outlive it and load the cores);
# tests of compiling opt in.
os.environ.setdefault("TENTACLE_BACKGROUND_COMPILE", "0")
os.environ.setdefault("TENTACLE_LOAD_COMPILED", "0")
