"""What `--no-strict` drops from a DBC before cantools parses it: the entries CAN database
editors write that cantools refuses even with strict=False (cantools PR #661: a file that
CANdb++ opens should load). Dropped are dlc-0 pseudo-messages such as Vector's
VECTOR__INDEPENDENT_SIG_MSG (and the statements about them), and VAL_ / SIG_VALTYPE_ entries
naming a message or signal the file does not define; everything else is left as it is."""

import re

# A double-quoted DBC string (backslash escapes allowed) or any other character but ';'.
_BODY = r'(?:"(?:[^"\\]|\\.)*"|[^";])*'
_MESSAGE = re.compile(r"^BO_[ \t]+(\d+)[ \t]+(\w+)[ \t]*:[ \t]*(\d+)[^\n]*(?:\n|$)"
                      r"((?:[ \t]+SG_[^\n]*(?:\n|$))*)", re.MULTILINE)
_SIGNAL = re.compile(r"^[ \t]+SG_[ \t]+(\w+)", re.MULTILINE)
_VALUE_ENTRY = re.compile(rf"^(VAL_|SIG_VALTYPE_)[ \t]+(\d+)[ \t]+(\w+){_BODY};[ \t]*\n?",
                          re.MULTILINE)
# Statements that name a message by id: comments, attributes, senders, multiplexing.
_ABOUT_MESSAGE = re.compile(rf'^(?:CM_[ \t]+(?:SG_|BO_)|BA_[ \t]+"\w+"[ \t]+(?:SG_|BO_)|'
                            rf"BO_TX_BU_|SG_MUL_VAL_)[ \t]+(\d+)\b{_BODY};[ \t]*\n?",
                            re.MULTILINE)


def lenient_dbc_text(text: str) -> tuple[str, list[str]]:
    """`text` without the entries cantools refuses even with strict=False, and a description
    of each dropped entry (empty when nothing was dropped)."""
    dropped: list[str] = []
    pseudo = set()
    signals: dict[str, set[str]] = {}
    for m in _MESSAGE.finditer(text):
        if int(m.group(3)) == 0:
            pseudo.add(m.group(1))
            dropped.append(f"pseudo-message {m.group(2)} (dlc 0)")
        else:
            signals[m.group(1)] = set(_SIGNAL.findall(m.group(4)))
    if pseudo:
        text = _MESSAGE.sub(lambda m: "" if m.group(1) in pseudo else m.group(0), text)
        text = _ABOUT_MESSAGE.sub(lambda m: "" if m.group(1) in pseudo else m.group(0), text)

    def keep(m: re.Match) -> str:
        kind, frame_id, signal = m.groups()
        if signal in signals.get(frame_id, ()):
            return m.group(0)
        if frame_id not in pseudo:
            dropped.append(f"{kind} {frame_id} {signal} (no such "
                           f"{'signal' if frame_id in signals else 'message'})")
        return ""

    return _VALUE_ENTRY.sub(keep, text), dropped
