"""Anatomical label conventions shared by the phantoms, preparation, unfolds and figures."""

from __future__ import annotations

from types import MappingProxyType

#: LASC'13 ``autolabels`` convention (Tobon-Gomez et al., IEEE TMI 2015), also used by the SUM
#: and Nuñez data: name → label value.
LASC_LABELS = MappingProxyType({"body": 36, "LAA": 37, "RIPV": 76, "RSPV": 77, "LIPV": 78, "LSPV": 79})

#: label value → name (inverse of :data:`LASC_LABELS`).
LASC_NAMES = MappingProxyType({v: k for k, v in LASC_LABELS.items()})

#: Code of each loop in the ``ostium`` point array of an opened LA (0: the vertex is on no loop).
OSTIUM_CODES = MappingProxyType({"MV": 1, "LSPV": 2, "LIPV": 3, "RSPV": 4, "RIPV": 5, "LAA": 6, "DEFECT": 7})

#: The openings other than the MV, in output order.
OPENING_NAMES = ("LSPV", "LIPV", "RSPV", "RIPV", "LAA")
