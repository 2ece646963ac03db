"""DBCs written by CAN database editors: `--no-strict` drops the entries cantools refuses even
with strict=False (dlc-0 pseudo-messages, VAL_ / SIG_VALTYPE_ of no signal) with one warning
naming them, loads the rest as cantools does, and the recording keeps the text unchanged."""

import cantools
import numpy as np
import pytest
from mcap.reader import make_reader

from rigval.acquisition.dbc import load_dbc_text, load_dbc_texts
from rigval.acquisition.dbc.lenient import lenient_dbc_text
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_bus_dbcs
from rigval.analysis.decode import decode_recording
from rigval.base.errors import RigvalError
from tests.acquisition.lenient_dbc_import import import_strict_then_lenient

# What CANdb++ writes: a pseudo-message holding the independent signals, a value table on it,
# and value tables / float types left behind on ids with no message.
EDITOR_DBC = '''VERSION ""

BU_: VCU

BO_ 256 Motor: 8 VCU
 SG_ Speed : 0|16@1+ (0.5,0) [0|20000] "rpm" Vector__XXX
 SG_ Mode : 16|8@1+ (1,0) [0|255] "" Vector__XXX

BO_ 3221225472 VECTOR__INDEPENDENT_SIG_MSG: 0 Vector__XXX
 SG_ Orphan : 0|8@1+ (1,0) [0|0] "" Vector__XXX

CM_ SG_ 3221225472 Orphan "a signal with no frame; ends ; here";
CM_ SG_ 256 Speed "motor speed";
BA_DEF_ SG_ "GenSigStartValue" INT 0 1000;
BA_ "GenSigStartValue" SG_ 3221225472 Orphan 3;
VAL_ 256 Mode 0 "Off" 1 "On; ready" ;
VAL_ 3221225472 Orphan 0 "A" 1 "B" ;
VAL_ 512 Ghost 0 "X" ;
VAL_ 256 Gone 2 "Y" ;
SIG_VALTYPE_ 600 Phantom : 1;
'''


def test_cantools_refuses_the_editor_dbc_even_without_strict():
    with pytest.raises(Exception, match="unused VAL_"):
        cantools.database.load_string(EDITOR_DBC, database_format="dbc", strict=False)


def test_lenient_text_names_each_dropped_entry_and_keeps_the_rest():
    text, dropped = lenient_dbc_text(EDITOR_DBC)
    assert dropped == [
        "pseudo-message VECTOR__INDEPENDENT_SIG_MSG (dlc 0)",
        "VAL_ 512 Ghost (no such message)",
        "VAL_ 256 Gone (no such signal)",
        "SIG_VALTYPE_ 600 Phantom (no such message)",
    ]
    assert "3221225472" not in text and "Ghost" not in text and "Phantom" not in text
    assert 'CM_ SG_ 256 Speed "motor speed";' in text
    assert 'VAL_ 256 Mode 0 "Off" 1 "On; ready" ;' in text  # a ';' inside a string kept whole
    # a DBC cantools accepts is left exactly as it is
    assert lenient_dbc_text(text) == (text, [])


def test_strict_refuses_with_the_hint_and_no_strict_loads_with_one_warning():
    with pytest.raises(RigvalError, match=r"editor\.dbc: invalid DBC: .*--no-strict"):
        load_dbc_text(EDITOR_DBC, "editor.dbc")
    warnings: list[str] = []
    db = load_dbc_text(EDITOR_DBC, "editor.dbc", strict=False, warnings=warnings)
    assert [m.name for m in db.messages] == ["Motor"]
    mode = db.get_message_by_name("Motor").get_signal_by_name("Mode")
    assert dict(mode.choices) == {0: "Off", 1: "On; ready"}
    assert len(warnings) == 1
    assert warnings[0].startswith("editor.dbc: --no-strict dropped what cantools refuses: ")
    for name in ("VECTOR__INDEPENDENT_SIG_MSG", "Ghost", "Gone", "Phantom"):
        assert name in warnings[0]
    # a second DBC of the same bus is made lenient the same way
    merged_warnings: list[str] = []
    other = EDITOR_DBC.replace("BO_ 256 Motor", "BO_ 257 Pump").replace("VAL_ 256", "VAL_ 257")
    merged = load_dbc_texts([("a.dbc", EDITOR_DBC), ("b.dbc", other.replace("CM_ SG_ 256", "CM_ SG_ 257"))],
                            strict=False, warnings=merged_warnings)
    assert sorted(m.name for m in merged.messages) == ["Motor", "Pump"]
    assert [w.split(":")[0] for w in merged_warnings] == ["a.dbc", "b.dbc"]


def test_import_no_strict_warns_once_decodes_and_keeps_the_dbc_text(tmp_path, capsys):
    n = 20
    data = np.zeros((n, 8), np.uint8)
    data[:, 0] = np.arange(n)  # Speed raw low byte
    data[:, 2] = np.arange(n) % 2  # Mode
    lengths = np.full(n, 8, np.uint8)
    frames = RawFrames.from_matrix(1_767_261_600_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000,
                       np.full(n, 256, np.uint32), np.zeros(n, np.uint8), lengths.copy(), lengths,
                       data, np.zeros(n, np.uint16), ["can0"], None)
    out, err = import_strict_then_lenient(tmp_path, capsys, frames, EDITOR_DBC)
    assert err.count("--no-strict dropped") == 1 and "VECTOR__INDEPENDENT_SIG_MSG" in err
    motor = decode_recording(out)["Motor"]
    assert motor["Speed"].tolist() == (np.arange(n) * 0.5).tolist()
    assert [m.name for m in read_bus_dbcs(out)["can0"].messages] == ["Motor"]
    with open(out, "rb") as f:
        texts = [a.data.decode() for a in make_reader(f).iter_attachments()
                 if a.name.endswith(".dbc")]
    assert texts == [EDITOR_DBC]  # the recording keeps what the editor wrote
