"""Vendor formats of electroanatomical mapping systems: CARTO 3 (:mod:`.carto`) and EnSite /
Precision DIF (:mod:`.ensite`). Readers only: each returns :class:`~cardiac_unfold.mesh.Mesh`
objects with named point arrays in documented units and plain tables, and raises
:class:`~cardiac_unfold.errors.InputFileError` naming the file and line of anything it cannot read.
"""
