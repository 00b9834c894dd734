"""Reads a bag written by `thrust_allocator replay --write` with the real `rosbags` package,
with the project's message types registered from msgs/msg/*.msg (not from the bag's schemas),
and prints, as JSON, each topic's type, message count and decoded messages (a message that
does not decode, like the dive's deliberate 4-byte one, shows as {"undecodable": reason}).

    python tests/replay/read_bag.py BAG_DIR MSG_DIR
"""

import json
import math
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def plain(v):
    """A message as JSON-ready data (a non-finite float as its text: JSON has no NaN)."""
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if hasattr(v, "__dataclass_fields__"):
        return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__ if k != "__msgtype__"}
    if hasattr(v, "tolist"):
        return plain(v.tolist())
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v


def main():
    bag, msg_dir = Path(sys.argv[1]), Path(sys.argv[2])
    ts = get_typestore(Stores.ROS2_HUMBLE)
    add = {}
    for f in sorted(msg_dir.glob("*.msg")):
        add.update(get_types_from_msg(f.read_text(), f"rov_thrust_allocator/msg/{f.stem}"))
    ts.register(add)
    out = {}
    with Reader(bag) as r:
        for c in r.connections:
            out[c.topic] = {"type": c.msgtype, "count": 0, "messages": []}
        for c, t, raw in r.messages():
            e = out[c.topic]
            e["count"] += 1
            try:
                d = plain(ts.deserialize_cdr(raw, c.msgtype))
            except Exception as x:  # the input is copied as recorded, undecodable ones too
                d = {"undecodable": str(x)}
            d["log_time"] = t
            e["messages"].append(d)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
