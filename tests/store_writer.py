"""A store writer for the crash test: appends and commits forever, reporting each returned commit.

Usage: python tests/store_writer.py STORE. Continues an existing store (as `explore` resumes), so the
sample appended at row i is always ``make_sample(i)``. Every 7th commit also records a capture, a
copy-on-write structural change, and the tiny initial capacity makes the store grow often.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from caver_cli.store import SampleStore  # noqa: E402
from tests.conftest import make_sample  # noqa: E402


def main(path: Path) -> None:
    print("READY", flush=True)
    store = (SampleStore.open(path, "r+") if path.exists()
             else SampleStore.create(path, config={"test": True}, seed=1, capacity=2))
    while True:
        i = len(store)
        store.append(make_sample(i))
        n = store.commit({"next": i + 1})
        print(f"C {n}", flush=True)
        if n % 7 == 0:
            store.add_capture(scene="s", scene_index=0, timestamp=float(n), rgb=np.full((48, 64, 3), n % 255,
                              np.uint8), depth=np.ones((48, 64), np.float32), intrinsics=np.eye(3),
                              extrinsics=np.eye(4))
            print(f"K {n}", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
