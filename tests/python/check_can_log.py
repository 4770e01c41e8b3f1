"""Independent check of hevmpc's CAN output (CI): python-can's can-utils log reader parses the
candump -L logs, cantools decodes the demand frames with the shipped DBC, and the values must be
the demands of hevmpc's JSON commands — those `hevmpc run --can-in` printed, and those in the
replay's own simulated bus (which the live loop was fed without its demand frames).

usage: check_can_log.py DBC RUN_CAN_OUT.log RUN_COMMANDS.jsonl REPLAY_BUS.log
"""
import json
import sys

import can
import cantools

dbc_path, out_log, commands_path, bus_log = sys.argv[1:5]
db = cantools.database.load_file(dbc_path)
demand_msg = next(m for m in db.messages if any("demand" in s.name.lower() for s in m.signals))
demand_sig = next(s.name for s in demand_msg.signals if "demand" in s.name.lower())
status_msg = db.get_message_by_name("HevmpcStatus")


def demands(path):
    """(segment or None, demand) of every demand frame in a candump -L log, in order."""
    out, segments = [], []
    for msg in can.CanutilsLogReader(path):
        if msg.arbitration_id == demand_msg.frame_id and not msg.is_extended_id:
            out.append(db.decode_message(msg.arbitration_id, msg.data)[demand_sig])
        elif msg.arbitration_id == status_msg.frame_id:
            segments.append(db.decode_message(msg.arbitration_id, msg.data)["Segment"])
    return out, segments


commands = [json.loads(line) for line in open(commands_path) if line.strip()]
sent, sent_segments = demands(out_log)
replayed, _ = demands(bus_log)
json_demands = [c["demand"] for c in commands]
assert len(sent) == len(commands) > 0, f"{len(sent)} demand frames, {len(commands)} commands"
assert sent == json_demands, "CAN demand frames differ from the JSON commands"
assert sent_segments == [c["segment"] for c in commands], "status frames' segments differ"
assert replayed == json_demands, "the live loop's demands differ from the replay's"
frames = sum(1 for _ in can.CanutilsLogReader(bus_log))
print(
    f"python-can read {frames} frames of the replay's bus and {len(sent) * 2} of the live loop's; "
    f"cantools decodes {len(sent)} demands equal to the JSON commands and to the replay's "
    f"(first {sent[:3]})"
)
