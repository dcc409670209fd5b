"""Where the project's files live. Every path the code reads from is defined here."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
ASSETS_DIR = REPO_DIR / "assets"
LHD_XML = ASSETS_DIR / "lhd" / "lhd.xml"
#: Generated MJCF of the machine presets other than the 14-t one (``tools/gen_machines.py``).
LHD_PRESETS_DIR = ASSETS_DIR / "lhd" / "presets"
LHD_SCENE_XML = ASSETS_DIR / "lhd" / "scene.xml"
CONFIGS_DIR = REPO_DIR / "configs"
#: Generated tunnels, one folder per tunnel id (``meshes/<id>/tunnel.xml`` + manifest).
MESHES_DIR = Path(os.environ.get("LHD_MESHES_DIR", REPO_DIR / "meshes"))
#: Training runs (``runs/<name>/``).
RUNS_DIR = Path(os.environ.get("LHD_RUNS_DIR", REPO_DIR / "runs"))
#: Synthetic scans written by ``lhd tunnel synth``.
SCANS_DIR = Path(os.environ.get("LHD_SCANS_DIR", REPO_DIR / "data" / "scans"))
#: Caches of expensive intermediate results (the tunnel decomposition), keyed by content hash.
CACHE_DIR = Path(os.environ.get("LHD_CACHE_DIR", REPO_DIR / ".cache"))
#: Third-party real scans, read in place and never copied into the repository.
SHARED_DATA_DIR = Path(os.environ.get("LHD_SHARED_DATA", REPO_DIR.parent / "shared" / "data"))
JINCHUAN_SCAN = SHARED_DATA_DIR / "jinchuan_drift_0421" / "2025-04-21-11-04-46.pcd"
