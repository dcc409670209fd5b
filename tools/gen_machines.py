#!/usr/bin/env python3
"""Generate the MJCF of every machine preset but the 14-t one (``lhd.xml`` itself) into
``assets/lhd/presets/<name>.xml``, atomically, from ``lhd.xml`` and
``lhd_mujoco/machine/presets.py``. Run after changing either; a test checks the committed files
are what this writes.

    .venv/bin/python tools/gen_machines.py [--check]
"""

from __future__ import annotations

import argparse
import sys

from lhd_mujoco.machine.generate import generated, preset_xml, write_presets


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="only report files that differ (exit 1 if any)"
    )
    args = parser.parse_args(argv)
    if args.check:
        stale = [
            str(path)
            for name, path in generated().items()
            if not path.exists() or path.read_text(encoding="utf-8") != preset_xml(name)
        ]
        for path in stale:
            print(f"stale: {path}")
        return 1 if stale else 0
    for path in write_presets():
        print(f"wrote {path} (python -m mujoco.viewer --mjcf {path})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
