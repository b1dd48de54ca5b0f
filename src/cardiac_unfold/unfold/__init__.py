"""Unfolding: the LA intrinsic parameterization (``la``) and the LV bull's-eye (``lv``, ``aha``)."""
