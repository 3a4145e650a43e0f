"""The authors' release layout (github.com/leobxpan/COPILOT, README): import it, and export ours to it.

Per ``<scene>/<sequence>/`` the release holds RGB and depth frames per view, a HuMoR
``motion_seq.npz``, ``penetration_label.npy`` and, for colliding sequences only, the per-view
``col_coords.npy`` / ``col_spot_timesteps.npy``. The importer builds a native dataset from those
files alone; docs/data.md states how each point the README leaves open is read, and why. What our
simulator knows beyond the release (camera poses, contact points, body, scene plans) is exported
in files named ``bench_*``, which the importer uses when present and never needs.

A sequence whose files break the reading is refused with one line naming it, the file and the bad
value; the others are imported, and every refusal is printed and kept in ``dataset.json``.
"""
from __future__ import annotations

from benchmark.data.official.export import export_official, humor_contacts, humor_motion
from benchmark.data.official.importer import ImportSummary, Refusal, import_official
from benchmark.data.official.readers import read_sequence

__all__ = ["ImportSummary", "Refusal", "export_official", "humor_contacts", "humor_motion", "import_official",
           "read_sequence"]
