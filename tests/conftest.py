import os

from hypothesis import settings

# `HYPOTHESIS_PROFILE=thorough pytest` runs every property on many more cases.
settings.register_profile("thorough", max_examples=3000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
