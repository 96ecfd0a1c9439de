"""stl-analyze and stl-replay on a recorded flight."""
import json
import shutil
import threading
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from rosutil import Spinner, wait_for
from stl_planner import analyze as cli
from stl_planner.analysis import flight_metrics, metric_topics, mission_from_bag, read_bag
from stl_planner.recorder import is_latched, message_class
from stl_planner.replay import raw_messages, replay

SHORT = Path(__file__).parent / "data" / "short_mission.yaml"


def test_analysis_reproduces_the_mission_report_exactly(short_flight, tmp_path, capsys):
    bag, report, result = short_flight
    out = tmp_path / "figs"
    assert cli.main([str(bag), "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    expected = {k: v for k, v in json.loads(report.read_text()).items() if k not in ("bag", "interrupted")}
    assert metrics == expected
    for name in ("path.png", "tracking.png", "solve_times.png", "robustness.png"):
        png = out / name
        assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "satisfied" in capsys.readouterr().out


@pytest.mark.timeout(120)
def test_stl_analyze_as_a_command_draws_the_same_beside_its_metrics(short_flight, tmp_path):
    """As a command (no ROS loaded) stl-analyze draws half the figures in a forked process: the
    same metrics.json and figures as in this process, where ROS is loaded and all is drawn here."""
    import subprocess
    import sys

    bag, _, _ = short_flight
    here, there = tmp_path / "here", tmp_path / "there"
    assert cli.main([str(bag), "--out", str(here)]) == 0
    done = subprocess.run([sys.executable, "-m", "stl_planner.analyze", str(bag), "--out", str(there)],
                          capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stderr
    assert "satisfied" in done.stdout and "Traceback" not in done.stderr
    assert json.loads((there / "metrics.json").read_text()) == json.loads((here / "metrics.json").read_text())
    for name in ("path.png", "tracking.png", "solve_times.png", "robustness.png"):
        assert (there / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


BESIDE = """
import os, sys
from pathlib import Path
from stl_planner import analyze, fleet_analysis
from stl_planner.analysis import BagError
assert "rclpy" not in sys.modules, "stl-analyze loads ROS"
out = Path(sys.argv[1])
def where():
    (out / "pid").write_text(str(os.getpid()))
assert analyze.beside(where, lambda: 42) == 42
assert int((out / "pid").read_text()) != os.getpid(), "not forked"
def bad():
    raise BagError("no messages on /cf1/pose")
def bug():
    raise TypeError("a bug")
def body_fails():
    raise BagError("the metrics' error")
for task, body, expected, text in ((bad, lambda: 1, BagError, "no messages on /cf1/pose"),
                                   (bug, lambda: 1, RuntimeError, "drawing the figures failed"),
                                   (bad, body_fails, BagError, "the metrics' error")):
    try:
        analyze.beside(task, body)
    except expected as err:
        assert text in str(err), err
    else:
        raise AssertionError(f"{task.__name__}: no {expected.__name__}")
print("ok")
"""


@pytest.mark.timeout(60)
def test_what_goes_wrong_in_the_forked_figures_comes_back(tmp_path):
    """beside(): the task runs in another process; its bad-bag error is raised again here (after
    the body's own, which comes first), a bug in it (its traceback printed there) as RuntimeError."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", BESIDE, str(tmp_path)], capture_output=True, text=True,
                          timeout=50)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
    assert "TypeError: a bug" in done.stderr          # the child's traceback, once


READ_BESIDE = """
import os, sys
from pathlib import Path
from stl_planner import analyze
from stl_planner.analysis import BagError, flight_metrics, metric_topics, mission_from_bag, read_bag
bag, out = sys.argv[1], Path(sys.argv[2])
def read(where=bag):
    (out / "pid").write_text(str(os.getpid()))
    data = read_bag(where, metric_topics()[0])
    data.get("/cf1/pose")[0]       # deserialised: the typestore has made its functions
    return data
here = read()
there = analyze.read_beside(read, meanwhile=lambda: None)
assert int((out / "pid").read_text()) != os.getpid(), "not forked"
def position(data, k):     # each typestore makes its own message classes: compare fields
    p = data.get("/cf1/pose")[k][1].pose.position
    return p.x, p.y, p.z
assert position(there, 3) == position(here, 3)
assert flight_metrics(there, mission_from_bag(there)) == flight_metrics(here, mission_from_bag(here))
def bug():
    raise TypeError("a bug")
for task, expected, text in ((lambda: read(out / "missing"), BagError, "no such bag"),
                             (bug, RuntimeError, "reading the bag failed")):
    try:
        analyze.read_beside(task, meanwhile=lambda: None)
    except expected as err:
        assert text in str(err), err
    else:
        raise AssertionError(f"no {expected.__name__}")
print("ok")
"""


@pytest.mark.timeout(60)
def test_a_bag_read_in_a_forked_process_comes_back_whole(short_flight, tmp_path):
    """read_beside(): stl-analyze reads the bag in a forked process while it imports matplotlib;
    the data comes back pickled (the typestore as its definitions: its generated functions do
    not pickle) and gives the same messages and metrics; a bad bag's error is raised here."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", READ_BESIDE, str(short_flight[0]), str(tmp_path)],
                          capture_output=True, text=True, timeout=50)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
    assert "TypeError: a bug" in done.stderr


def test_bag_data_pickles_after_its_messages_were_deserialised(short_flight):
    import pickle

    data = read_bag(short_flight[0], metric_topics()[0])
    def position(data):
        p = data.get("/cf1/pose")[0][1].pose.position
        return p.x, p.y, p.z

    first = position(data)
    again = pickle.loads(pickle.dumps(data))
    assert position(again) == first
    assert flight_metrics(again, mission_from_bag(again)) == flight_metrics(data, mission_from_bag(data))


def test_a_bag_is_read_with_its_own_type_definitions_else_with_jazzys(short_flight, tmp_path):
    """Building rosbags' Jazzy typestore is 0.2 s: a bag that carries its definitions (every
    MCAP bag rosbag2 writes) is read without it; one without (an older sqlite3 bag) with it."""
    import sqlite3

    from rosbags.rosbag2 import StoragePlugin, Writer

    from stl_planner.analysis import jazzy_typestore

    jazzy_typestore.cache_clear()
    data = read_bag(short_flight[0], metric_topics()[0])
    assert data.get("/cf1/pose")[0][1].header.frame_id
    assert jazzy_typestore.cache_info().currsize == 0

    ts = jazzy_typestore()
    with Writer(tmp_path / "old", version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        w.write(conn, 1, ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    (db,) = (tmp_path / "old").glob("*.db3")
    with sqlite3.connect(db) as connection:
        connection.execute("delete from message_definitions")
    connection.close()
    assert read_bag(tmp_path / "old").get("/chatter")[0][1].data == "hi"


INTERRUPTED = """
import importlib.abc, sys
where, bag, out = sys.argv[1:4]
def interrupt(*args, **kwargs):
    raise KeyboardInterrupt      # a Ctrl-C landing here, at a known point
if where == "import":
    class Finder(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name == "stl_planner.analysis":
                interrupt()
    sys.meta_path.insert(0, Finder())
else:
    from stl_planner import analyze
    setattr(analyze, where, interrupt)
from stl_planner.executables import stl_analyze
sys.argv = ["stl-analyze", bag, "--out", out]
sys.exit(stl_analyze())
"""


@pytest.mark.timeout(120)
@pytest.mark.parametrize("where", ["import",                  # during the imports
                                   "read_bag",                # in the reading process
                                   "figure_path",             # in the drawing process
                                   "figure_solve_times"])     # here, while the other draws
def test_a_ctrl_c_anywhere_ends_stl_analyze_with_one_line_and_130(short_flight, tmp_path, where):
    """A Ctrl-C ended stl-analyze with a traceback (and, landing in a forked process, a
    RuntimeError): now one line and exit status 130, wherever it lands."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", INTERRUPTED, where, str(short_flight[0]), str(tmp_path)],
                          capture_output=True, text=True, timeout=100)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines() == [
        "stl-analyze: interrupted (Ctrl-C); metrics.json and the figures not yet written are missing"]
    assert not (tmp_path / "metrics.json").exists()


IMPORT_INTERRUPTED = """
import importlib.abc, sys
program, module = sys.argv[1:3]
class Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == module:
            raise KeyboardInterrupt      # a Ctrl-C during the program's imports
sys.meta_path.insert(0, Finder())
from stl_planner import executables
sys.argv = [program, "x"]
sys.exit(executables.PROGRAMS[program]())
"""


@pytest.mark.timeout(60)
@pytest.mark.parametrize("program, module, lost", [("stl-replay", "rclpy", "the rest of the bag is not published"),
                                                   ("stl-certify", "scipy", "nothing is proved")])
def test_a_ctrl_c_during_the_imports_ends_replay_and_certify_with_one_line(program, module, lost):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", IMPORT_INTERRUPTED, program, module], capture_output=True,
                          text=True, timeout=50)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines() == [f"{program}: interrupted (Ctrl-C); {lost}"]


def test_replay_calls_only_a_reader_error_a_bad_bag(short_flight, tmp_path, monkeypatch):
    """stl-replay's reader turned every exception into "cannot read the bag", a bug in the
    loop too; now only what the bag readers raise for a file that is not a complete bag."""
    from rosbags.highlevel import AnyReader

    from stl_planner.analysis import BagError

    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    (junk / "junk_0.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(BagError, match="cannot read the bag"):
        list(raw_messages(junk))

    def broken(self, *args, **kwargs):
        raise TypeError("a bug, not a bad bag")
        yield

    monkeypatch.setattr(AnyReader, "messages", broken)
    with pytest.raises(TypeError, match="a bug"):
        list(raw_messages(short_flight[0]))


def test_a_bare_mcap_file_reads_the_same(short_flight, tmp_path):
    bag, _, _ = short_flight
    (mcap,) = bag.glob("*.mcap")
    loose = tmp_path / "flight.mcap"
    shutil.copy(mcap, loose)                       # no metadata.yaml beside it
    topics, first = metric_topics()
    a, b = read_bag(bag, topics, first), read_bag(loose, topics, first)
    assert flight_metrics(a, mission_from_bag(a)) == flight_metrics(b, mission_from_bag(b))


def test_a_message_that_cannot_be_deserialised_is_a_bad_bag(tmp_path, capsys):
    """A corrupted message (rosbags' writer stores no CRCs, so nothing notices before it is
    deserialised) ended stl-analyze with rosbags' SerdeError and a traceback: now one line
    naming the bag, topic and message, and exit status 2."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from stl_planner.analysis import jazzy_typestore

    ts = jazzy_typestore()
    with Writer(tmp_path / "bad", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/cf1/stl_plan/mission_active", "std_msgs/msg/String", typestore=ts)
        w.write(conn, 1, b"\x00\x01\x00\x00" + (5).to_bytes(4, "little") + b"\xff\xfe\xfd\xfc\x00")
    assert cli.main([str(tmp_path / "bad"), "--out", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"stl-analyze: {tmp_path / 'bad'}: /cf1/stl_plan/mission_active: message 1 of 1 "
                           "cannot be deserialised as std_msgs/msg/String")


def _with_unknown_channel(data: bytes) -> bytes:
    """An MCAP file whose first message record in its last (uncompressed) chunk names a
    channel the file does not have, as a corrupted byte would."""
    import io

    from mcap.reader import make_reader

    chunks = make_reader(io.BytesIO(data)).get_summary().chunk_indexes
    assert len(chunks) > 1
    chunk = max(chunks, key=lambda c: c.chunk_start_offset)
    assert chunk.compression == ""
    at = chunk.chunk_start_offset + 1 + 8 + 8 + 8 + 8 + 4        # opcode, length, times, size, crc
    at += 4 + int.from_bytes(data[at:at + 4], "little") + 8       # compression, records' length
    while data[at] != 0x05:                                       # to the first Message record
        at += 1 + 8 + int.from_bytes(data[at + 1:at + 9], "little")
    corrupted = bytearray(data)
    corrupted[at + 9:at + 11] = (0xFFFF).to_bytes(2, "little")
    return bytes(corrupted)


def test_a_corrupted_chunk_of_a_bare_mcap_is_read_as_a_cut_file(short_flight, tmp_path, capsys):
    """mcap's reader raised a KeyError out of a chunk with a corrupted channel id (and an
    OverflowError out of a corrupted record length), which ended stl-analyze with a
    traceback: the file is now read up to that chunk, as a cut one, with the warning."""
    (mcap,) = short_flight[0].glob("*.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(_with_unknown_channel(mcap.read_bytes()))
    data = read_bag(bad, metric_topics()[0])
    assert data.truncated is not None and "unknown channel" in data.truncated["reason"]
    assert data.get("/cf1/pose")                   # what the earlier chunks hold
    assert cli.main([str(bad), "--out", str(tmp_path / "out")]) == 0
    assert "stl-analyze: warning:" in capsys.readouterr().err


def test_compare_prints_one_row_per_bag(short_flight, capsys):
    bag, _, _ = short_flight
    assert cli.main(["--compare", str(bag), str(bag)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3 and "robustness" in lines[0] and "short_mission" in lines[1]


def _with_status_value(bag: Path, out: Path, status: str, key: str, value: str) -> Path:
    """A copy of `bag` whose first /diagnostics status named `status` that has `key` says `value`
    for it (a damaged bag, or another tool publishing a status of the same name)."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    from stl_planner.analysis import jazzy_typestore

    ts = jazzy_typestore()
    KeyValue = ts.types["diagnostic_msgs/msg/KeyValue"]
    changed = False
    with Reader(bag) as reader, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=ts) for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            if conn.topic == "/diagnostics" and not changed:
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                for st in msg.status:
                    if st.name == status and any(kv.key == key for kv in st.values):
                        st.values = [KeyValue(key=kv.key, value=value if kv.key == key else kv.value)
                                     for kv in st.values]
                        changed = True
                        raw = ts.serialize_cdr(msg, conn.msgtype)
                        break
            writer.write(conns[conn.id], stamp, raw)
    assert changed
    return out


@pytest.mark.parametrize("node, key", [("mpc_node", "solve_time_ms"), ("planner_node", "solve_time_ms"),
                                       ("planner_node", "mission_start_s"), ("planner_node", "robustness")])
def test_a_status_value_that_is_not_a_number_is_a_bad_bag(short_flight, tmp_path, capsys, node, key):
    """A recorded status value the analysis reads as a number but is not one (a damaged bag, or
    another tool's status of the same name) ended stl-analyze with Python's ValueError and a
    traceback: now one line naming the bag, the status, its key and value, and exit status 2."""
    bag = _with_status_value(short_flight[0], tmp_path / "bag", f"cf1/{node}", key, "abc")
    assert cli.main([str(bag), "--out", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"stl-analyze: {bag}: /diagnostics: cf1/{node} at ")
    assert line.endswith(f"s: {key} = 'abc' is not a number")


def test_bad_input_is_one_line_and_nonzero(short_flight, tmp_path, capsys):
    bag, _, _ = short_flight
    assert cli.main([str(tmp_path / "missing")]) == 2
    truncated = tmp_path / "truncated.mcap"
    (mcap,) = bag.glob("*.mcap")
    truncated.write_bytes(mcap.read_bytes()[:5000])
    assert cli.main([str(truncated)]) == 2
    other = tmp_path / "other.yaml"
    other.write_text(SHORT.read_text().replace("A: {min", "C: {min").replace("F[0,10] A", "F[0,10] C"))
    assert cli.main([str(bag), "--mission", str(other), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("stl-analyze: ") for line in err)
    assert "does not match" in err[2]


def test_a_bag_without_the_needed_topics(tmp_path, capsys):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "empty", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        w.write(conn, 1, ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    assert cli.main([str(tmp_path / "empty")]) == 2
    assert "no mission" in capsys.readouterr().err


@pytest.mark.timeout(120)
def test_replay_publishes_the_recorded_messages_in_order(short_flight):
    """Every recorded message comes back byte for byte, each topic in its recorded order.
    (Across topics DDS gives no ordering guarantee, so only the publishing side is in global
    bag order: the replayer walks the bag by timestamp.)"""
    bag, _, _ = short_flight
    topics = ["/cf1/pose", "/cf1/stl_plan/mission_active", "/cf1/reference_trajectory"]
    recorded = list(raw_messages(bag, set(topics)))
    stamps = [t for t, _, _, _ in recorded]
    assert stamps == sorted(stamps)
    with Spinner() as ros:
        got, lock = {t: [] for t in topics}, threading.Lock()
        sink = Node("sink", context=ros.context)

        def keep(topic, data):
            with lock:
                got[topic].append(bytes(data))

        for topic, msgtype in (("/cf1/pose", "geometry_msgs/msg/PoseStamped"),
                               ("/cf1/stl_plan/mission_active", "std_msgs/msg/String"),
                               ("/cf1/reference_trajectory", "trajectory_msgs/msg/MultiDOFJointTrajectory")):
            qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if is_latched(topic) else DurabilityPolicy.VOLATILE)
            sink.create_subscription(message_class(msgtype), topic, lambda m, t=topic: keep(t, m), qos, raw=True)
        ros.add(sink)
        counts = replay(bag, rate=20.0, topics=topics, context=ros.context, wait_for_subscribers=10.0)
        expected = {t: [raw for _, topic, _, raw in recorded if topic == t] for t in topics}
        assert counts == {t: len(v) for t, v in expected.items()}
        wait_for(lambda: sum(map(len, got.values())) >= len(recorded), 20, "every replayed message")
    assert got == expected


def _diagnostic_array(stamp_s: int, statuses):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    msg = DiagnosticArray()
    msg.header.stamp.sec = stamp_s
    for name, values in statuses:
        msg.status.append(DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v) for k, v in values.items()]))
    return serialize_message(msg)


def test_a_nodes_diagnostics_leave_the_other_nodes_arrays_undeserialised():
    """The MPC's array every tick is most of /diagnostics: the planner's statuses (which the
    mission segments need before anything is drawn) are read without deserialising those, and
    are the same as a pass over every array (a status name that only contains the node's, or an
    array with several nodes' statuses, included)."""
    from rosbags.typesys import Stores, get_typestore

    from stl_planner.analysis import BagData, diagnostics

    typestore = get_typestore(Stores.ROS2_JAZZY)
    data = BagData(Path("synthetic"))
    arrays = [[("cf1/mpc_node", {"solve_time_ms": str(k)})] for k in range(40)]
    arrays[7].append(("cf1/planner_node", {"mission_seq": "1"}))
    arrays[20] = [("cf1/planner_node", {"mission_seq": "2", "accepted": "True"})]
    arrays[30] = [("xcf1/planner_node", {"mission_seq": "9"})]
    for k, statuses in enumerate(arrays):
        data.add("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", k, _diagnostic_array(k, statuses), typestore)

    got = diagnostics(data, "planner_node", "cf1")
    assert got == [(7.0, {"mission_seq": "1"}), (20.0, {"mission_seq": "2", "accepted": "True"})]
    assert sorted(data.messages["/diagnostics"]._msgs) == [7, 20, 30]     # the others never read
    assert [t for t, _ in diagnostics(data, "mpc_node", "cf1")] == [float(k) for k in range(40) if k not in (20, 30)]


def test_a_reference_that_cannot_be_deserialised_is_a_bad_bag_not_a_refused_one():
    """recorded_references turned every ValueError into "no valid reference" (the MPC refused
    it too), a BagError (a ValueError) of a corrupted message among them: the figures were drawn
    without it and nothing said the bag was corrupted."""
    from stl_planner.analysis import BagData, BagError, jazzy_typestore

    data = BagData(Path("synthetic"))
    data.add("/cf1/reference_trajectory", "trajectory_msgs/msg/MultiDOFJointTrajectory", 1,
             b"\x00\x01\x00\x00" + b"\xff" * 12, jazzy_typestore())
    with pytest.raises(BagError, match="reference_trajectory: message 1 of 1 cannot be deserialised"):
        cli.recorded_references(data)
