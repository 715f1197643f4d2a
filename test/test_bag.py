"""MCAP bags without a ROS graph: schemas, the writer, the scanning reader, repair, analysis
and the bag command line, checked with an independent reader (rosbags, stored schemas only)."""

from __future__ import annotations

import io
import json
import os
import stat
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from mcap.writer import Writer
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import Marker

from msg_adapters.cloud import flagellum_cloud
from msg_adapters.state import pose_stamped, twist_stamped
from superhelix_ros import cli
from superhelix_ros.bag import BagError, BagWriter, open_bag, repair
from superhelix_ros.bag.analysis import load, plot, summarize
from superhelix_ros.bag.schema import (
    SEPARATOR,
    message_definition,
    share_directory,
    type_hash,
    type_name_of,
)

TYPES = [PoseStamped, TwistStamped, Odometry, PointCloud2, PathMsg, Marker, Clock,
         DiagnosticArray]
STATE = {"history": "keep_last", "depth": 10, "reliability": "reliable",
         "durability": "volatile"}
CLOUD = {"history": "keep_last", "depth": 5, "reliability": "best_effort",
         "durability": "volatile"}


def rosbags_read(path: Path) -> dict[str, list]:
    """Every message decoded by rosbags from the schemas stored in the file alone."""
    out: dict[str, list] = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def straight_run(path: Path, n: int = 200, rate: float = 100.0, v=(1e-6, -2e-6, 3e-6),
                 flush_interval: float = 1.0, chunk_size: int = 1 << 20, **run) -> Path:
    """A bag of a body moving at constant velocity v (m/s), with twists, clouds, metadata."""
    bag = BagWriter(path, flush_interval=flush_interval, chunk_size=chunk_size)
    bag.add_topic("/swimmer/pose", "geometry_msgs/msg/PoseStamped", [STATE])
    bag.add_topic("/swimmer/twist", "geometry_msgs/msg/TwistStamped", [STATE])
    bag.add_topic("/swimmer/flagellum", "sensor_msgs/msg/PointCloud2", [CLOUD])
    bag.add_metadata("superhelix_ros", {"species": json.dumps("test"),
                                        "gait": json.dumps({"R": 1.5, "K": 0.2}), **run})
    q = np.array([1.0, 0.0, 0.0, 0.0])
    t0 = 1_700_000_000_000_000_000
    for i in range(n):
        t = i / rate
        log = t0 + int(round(t * 1e9))
        x = np.array(v) * t
        bag.write("/swimmer/pose", serialize_message(pose_stamped(t, x, q)), log)
        bag.write("/swimmer/twist", serialize_message(twist_stamped(t, np.array(v),
                                                                    np.array([0, 0, 2.0]))), log)
        if i % 10 == 0:
            pts = x + np.linspace(0, 1e-5, 50)[:, None] * np.array([0, 0, 1.0])
            cloud = flagellum_cloud(t, pts, np.linspace(0, 1e-5, 50), np.zeros((50, 3)))
            bag.write("/swimmer/flagellum", serialize_message(cloud), log)
    bag.close()
    return path


def test_schema_is_the_installed_definition_with_each_dependency_once():
    for cls in TYPES:
        name = type_name_of(cls)
        text = message_definition(name)
        parts = text.split(f"\n{SEPARATOR}\n")
        pkg, _, typ = name.split("/")
        assert parts[0] == (share_directory(pkg) / "msg" / f"{typ}.msg").read_text()
        deps = []
        for part in parts[1:]:
            header, body = part.split("\n", 1)
            assert header.startswith("MSG: ")
            dep_pkg, dep = header[5:].split("/")
            assert body == (share_directory(dep_pkg) / "msg" / f"{dep}.msg").read_text()
            deps.append(f"{dep_pkg}/msg/{dep}")
        desc = json.loads((share_directory(pkg) / "msg" / f"{typ}.json").read_text())
        refs = desc["type_description_msg"]["referenced_type_descriptions"]
        assert sorted(deps) == sorted(r["type_name"] for r in refs)
        assert len(deps) == len(set(deps))
        assert type_hash(name).startswith("RIHS01_")


def test_unknown_message_type_is_refused_when_declaring_a_topic(tmp_path):
    bag = BagWriter(tmp_path / "x.mcap")
    with pytest.raises(BagError, match="no_such_msgs"):
        bag.add_topic("/x", "no_such_msgs/msg/Thing", [STATE])
    with pytest.raises(BagError, match="add_topic first"):
        bag.write("/y", b"")
    bag.close()


def test_written_bag_decodes_with_rosbags_from_stored_schemas_only(tmp_path):
    path = straight_run(tmp_path / "run.mcap")
    msgs = rosbags_read(path)
    assert {k: len(v) for k, v in msgs.items()} == {"/swimmer/pose": 200, "/swimmer/twist": 200,
                                                    "/swimmer/flagellum": 20}
    assert msgs["/swimmer/pose"][-1].pose.position.z == pytest.approx(3e-6 * 1.99)
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn in reader.connections:
            (qos,) = conn.ext.offered_qos_profiles
            expected = CLOUD if conn.topic == "/swimmer/flagellum" else STATE
            assert qos.reliability.name.lower() == expected["reliability"]
            assert qos.depth == expected["depth"]


def test_channel_metadata_and_run_metadata_round_trip(tmp_path):
    path = straight_run(tmp_path / "run.mcap", eta=json.dumps(0.0148))
    bag = open_bag(path)
    assert bag.complete and not bag.warnings
    meta = bag.topics["/swimmer/flagellum"]["metadata"]
    (qos,) = yaml.safe_load(meta["offered_qos_profiles"])
    assert qos["reliability"] == "best_effort" and qos["depth"] == 5
    assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert meta["topic_type_hash"] == type_hash("sensor_msgs/msg/PointCloud2")
    assert bag.topics["/swimmer/pose"]["schema_encoding"] == "ros2msg"
    run = load(path).run
    assert run["gait"] == {"R": 1.5, "K": 0.2} and run["eta"] == 0.0148
    with open(path, "rb") as f:
        from mcap.reader import make_reader

        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 420
    assert summary.statistics.channel_message_counts  # statistics written


def test_bag_directory_gets_a_rosbag2_metadata_yaml(tmp_path):
    path = straight_run(tmp_path / "run_dir", n=50)
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_dir_0.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    assert counts == {"/swimmer/pose": 50, "/swimmer/twist": 50, "/swimmer/flagellum": 5}
    assert sum(len(v) for v in rosbags_read(path).values()) == 105
    with pytest.raises(BagError, match="not empty"):
        BagWriter(path)


def test_truncated_bag_yields_its_complete_chunks_and_repair_restores_it(tmp_path):
    path = straight_run(tmp_path / "run.mcap", n=400, flush_interval=0.0)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    bag = open_bag(cut)
    assert not bag.complete and "ends early" in bag.warnings[0]
    n = bag.counts["/swimmer/pose"]
    assert 0 < n < 400
    with pytest.raises(Exception):  # noqa: B017 - an indexed reader rejects it
        rosbags_read(cut)
    fixed, _, _ = repair(cut, tmp_path / "fixed.mcap")
    assert len(rosbags_read(fixed)["/swimmer/pose"]) == n
    before = cut.read_bytes()
    default, _, _ = repair(cut)  # beside the input, which is left alone
    assert default == tmp_path / "cut.repaired.mcap" and cut.read_bytes() == before
    with pytest.raises(BagError, match="already exists: repair never overwrites"):
        repair(cut)
    repair(cut, in_place=True)  # only when asked
    assert open_bag(cut).complete and open_bag(cut).counts["/swimmer/pose"] == n


def _flip(data: bytes, offset: int) -> bytes:
    return data[:offset] + bytes([data[offset] ^ 0xFF]) + data[offset + 1:]


def _damaged_set(data: bytes) -> dict[str, bytes]:
    """Flipped bytes in the header, the metadata record, the first and a middle chunk, the
    summary and the footer, and truncations (the offsets come from the file's own summary)."""
    from mcap.reader import make_reader

    summary = make_reader(io.BytesIO(data)).get_summary()
    chunks = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    meta = summary.metadata_indexes[0].offset
    footer_start = len(data) - 8 - 29
    return {
        "header": _flip(data, 12),
        "metadata length": _flip(data, meta + 3),
        "first chunk": _flip(data, chunks[0] + 60),
        "middle chunk": _flip(data, chunks[len(chunks) // 2] + 60),
        "summary": _flip(data, (chunks[-1] + footer_start) // 2 + len(data) // 200),
        "footer": _flip(data, footer_start + 12),
        "cut at 60 %": data[: int(0.6 * len(data))],
        "cut at 99 %": data[: int(0.99 * len(data))],
        # no summary to index: the chunks after the damage are found by searching the bytes
        "middle chunk, cut": _flip(data, chunks[len(chunks) // 2] + 60)[: chunks[-1] + 10],
    }


def test_damaged_bags_are_repaired_to_at_least_what_the_index_and_a_plain_read_allow(tmp_path):
    path = straight_run(tmp_path / "run.mcap", n=600, flush_interval=0.0, chunk_size=4096)
    data = path.read_bytes()
    total = open_bag(path).counts["/swimmer/pose"]
    for name, damaged in _damaged_set(data).items():
        bad = tmp_path / f"{name.replace(' ', '_')}.mcap"
        bad.write_bytes(damaged)
        plain = open_bag(bad).counts.get("/swimmer/pose", 0)
        target, _, found = repair(bad)
        assert bad.read_bytes() == damaged, name  # the input is never modified
        kept = open_bag(target)
        assert kept.complete, name
        got = kept.counts.get("/swimmer/pose", 0)
        assert got >= plain, name
        if name.endswith("chunk"):  # one damaged chunk: every other chunk is recovered
            assert found.damaged_chunks == 1 and got >= total - 4096 // 60, (name, got)
        elif name == "middle chunk, cut":  # all but the damaged and the cut last chunk
            assert found.found.get("resync", 0) > 0 and got >= total - 2 * 4096 // 60, got
        elif name not in ("cut at 60 %",):
            assert got == total, (name, got, plain)
        assert len(rosbags_read(target)["/swimmer/pose"]) == got, name


def test_unwritable_path_and_full_disk_are_reported_clearly(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(BagError, match=r"cannot record to .*file/run.mcap"):
        BagWriter(blocker / "run.mcap")
    if os.path.exists("/dev/full"):
        with pytest.raises(BagError, match="cannot record to /dev/full: it is a device"):
            BagWriter("/dev/full")


def test_an_existing_bag_or_file_is_never_overwritten(tmp_path):
    old = straight_run(tmp_path / "old.mcap", n=5)
    before = old.read_bytes()
    notes = tmp_path / "notes.txt"
    notes.write_text("keep me")
    for path in (old, notes):
        with pytest.raises(BagError, match="exists: allowed a path that does not exist yet"):
            BagWriter(path)
    assert old.read_bytes() == before and notes.read_text() == "keep me"
    full = tmp_path / "full_dir"
    full.mkdir()
    (full / "x").write_text("x")
    with pytest.raises(BagError, match="exists and is not empty"):
        BagWriter(full)


def test_refused_repair_and_unknown_plot_format_leave_nothing_and_say_one_line(tmp_path, capsys):
    text = tmp_path / "text.txt"
    text.write_text("not a bag")
    code, _, err = run_cli(capsys, "bag", "repair", str(text))
    assert code == 2 and "not an MCAP file" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["text.txt"]  # no stray .repair file
    bag = straight_run(tmp_path / "run.mcap", n=5)
    code, _, err = run_cli(capsys, "analyze", str(bag), "--plot", str(tmp_path / "x.xyz"))
    assert code == 2 and "cannot write the plot" in err and "Traceback" not in err


FILL_DISK = """
import resource, signal, sys
from rclpy.serialization import serialize_message
from geometry_msgs.msg import PoseStamped
from superhelix_ros.bag import BagWriter
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))  # the 'disk' holds 300 kB
errors = []
bag = BagWriter(sys.argv[1], flush_interval=0.0, on_error=errors.append)
bag.add_topic("/p", "geometry_msgs/msg/PoseStamped", [{}])
for i in range(40000):
    bag.write("/p", serialize_message(PoseStamped()), i)
bag.close()
print(errors[0] if errors else "no error")
"""


def test_disk_full_mid_recording_stops_it_and_keeps_what_was_written(tmp_path):
    import subprocess

    path = tmp_path / "full.mcap"
    out = subprocess.run([sys.executable, "-c", FILL_DISK, str(path)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"recording to {path} failed: File too large" in out.stdout
    bag = open_bag(path)
    assert not bag.complete and bag.counts["/p"] > 1000


def test_analysis_of_a_straight_run_gives_its_exact_velocities_and_a_png(tmp_path):
    path = straight_run(tmp_path / "run.mcap")
    data = load(path, clouds="all")
    assert data.positions.shape == (200, 3) and data.quaternions.shape == (200, 4)
    assert len(data.clouds) == 20 and set(data.clouds[0][1]) >= {"x", "y", "z", "s"}
    out = summarize(data)
    assert np.allclose(out["mean_lab_velocity"], [1e-6, -2e-6, 3e-6], rtol=1e-9)
    assert np.allclose(out["mean_body_velocity"], [1e-6, -2e-6, 3e-6], rtol=1e-9)
    assert np.allclose(out["mean_body_angular_velocity"], [0, 0, 2.0])
    assert out["counts"]["/swimmer/pose"] == 200
    assert out["duration_s"] == pytest.approx(1.99)
    png = plot(data, tmp_path / "run.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def run_cli(capsys, *args) -> tuple[int, str, str]:
    code = cli.main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_command_prints_velocities_json_and_writes_a_plot(tmp_path, capsys):
    path = straight_run(tmp_path / "run.mcap")
    code, out, _ = run_cli(capsys, "analyze", str(path), "--json", "--plot",
                           str(tmp_path / "a.png"))
    assert code == 0
    result = json.loads(out)
    assert np.allclose(result["mean_lab_velocity"], [1e-6, -2e-6, 3e-6])
    assert (tmp_path / "a.png").exists()
    code, out, _ = run_cli(capsys, "analyze", str(path))
    assert code == 0 and "<U> lab      (+1, -2, +3) um/s" in out


def _foreign_bag(path: Path, encoding: str, schema_name: str, also_good: bool) -> Path:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema(schema_name, encoding, b"int32 x\n")
        cid = w.register_channel("/weird", "cdr", sid)
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x05\x00\x00\x00", 1)
        if also_good:
            good = w.register_schema(
                "geometry_msgs/msg/PoseStamped", "ros2msg",
                message_definition("geometry_msgs/msg/PoseStamped").encode())
            gid = w.register_channel("/pose", "cdr", good)
            for i in range(3):
                msg = pose_stamped(float(i), np.array([i * 1e-6, 0, 0]), np.array([1.0, 0, 0, 0]))
                w.add_message(gid, 10 + i, serialize_message(msg), 10 + i)
        w.finish()
    return path


@pytest.mark.parametrize("encoding, schema_name, reason", [
    ("protobuf", "foo.Bar", "schema encoding 'protobuf'"),
    ("ros2msg", "foo_msgs/msg/Bar", "'foo_msgs' is not installed"),
])
def test_partly_bad_bag_yields_what_can_be_read_with_a_warning(tmp_path, capsys, encoding,
                                                              schema_name, reason):
    path = _foreign_bag(tmp_path / "b.mcap", encoding, schema_name, also_good=True)
    code, out, err = run_cli(capsys, "analyze", str(path), "--json")
    assert code == 0
    assert json.loads(out)["mean_lab_velocity"] == pytest.approx([1e-6, 0, 0])
    assert "superhelix: warning: skipped topic /weird" in err and reason in err
    bad = _foreign_bag(tmp_path / "c.mcap", encoding, schema_name, also_good=False)
    code, _, err = run_cli(capsys, "analyze", str(bad))
    assert code == 2 and err.startswith("superhelix: error: ") and reason in err


@pytest.mark.parametrize("content, words", [
    (b"", "not an MCAP file"),
    (b"hello world, not a bag", "not an MCAP file"),
    (b"\x89MCAP0\r\n\x01", "no topic can be decoded"),
])
def test_malformed_bag_gives_one_line_and_exit_2(tmp_path, capsys, content, words):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    for command in (["analyze", str(path)], ["bag", "repair", str(path), "-o",
                                            str(tmp_path / "o.mcap")]):
        code, _, err = run_cli(capsys, *command)
        if command[0] == "bag":
            words = "no intact record to recover: nothing written"
            assert not (tmp_path / "o.mcap").exists()
        assert code == 2, err
        lines = err.strip().splitlines()
        assert lines[-1].startswith("superhelix: error: ") and words in err
        assert "Traceback" not in err


def test_missing_bag_and_malformed_metadata_yaml_are_errors(tmp_path, capsys):
    code, _, err = run_cli(capsys, "analyze", str(tmp_path / "nope.mcap"))
    assert code == 2 and "does not exist" in err
    d = tmp_path / "dir"
    d.mkdir()
    for text, words in (("rosbag2_bagfile_information: [oops", "while parsing"),
                        ("", "(empty)"),
                        ("rosbag2_bagfile_information:\n  relative_file_paths: 5\n",
                         "relative_file_paths = 5: allowed a list of file names"),
                        ("rosbag2_bagfile_information: {}\n", "missing key")):
        (d / "metadata.yaml").write_text(text)
        for command in (["analyze", str(d)], ["bag", "repair", str(d)]):
            code, _, err = run_cli(capsys, *command)
            lines = err.strip().splitlines()
            assert code == 2 and len(lines) == 1 and "malformed" in err and words in err, err


def test_cli_module_is_importable_without_ros_for_the_core_commands():
    import subprocess

    code = ("import sys, superhelix_ros.cli; "
            "assert 'rclpy' not in sys.modules, 'cli pulled in rclpy'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_topic_of_the_wrong_type_is_refused_naming_the_fitting_ones(tmp_path, capsys):
    path = straight_run(tmp_path / "run.mcap", n=20)
    for flag, topic, words in (("--pose-topic", "/swimmer/flagellum", "(/swimmer/pose)"),
                               ("--twist-topic", "/swimmer/pose", "(/swimmer/twist)")):
        code, _, err = run_cli(capsys, "analyze", str(path), flag, topic)
        lines = err.strip().splitlines()
        assert code == 2 and lines[-1].startswith("superhelix: error: ") and words in err
        assert "Traceback" not in err and "allowed a topic of type" in err


def test_a_plot_name_without_suffix_is_reported_as_the_file_written(tmp_path, capsys):
    path = straight_run(tmp_path / "run.mcap", n=20)
    code, out, _ = run_cli(capsys, "analyze", str(path), "--plot", str(tmp_path / "fig"))
    assert code == 0 and f"plot         {tmp_path / 'fig.png'}" in out
    assert (tmp_path / "fig.png").is_file()


def _mcap_with_equal_messages(path: Path, n: int = 100) -> Path:
    """A valid MCAP from a writer that leaves the sequence 0: pairs of equal-keyed messages."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("geometry_msgs/msg/PoseStamped", "ros2msg",
                                message_definition("geometry_msgs/msg/PoseStamped").encode())
        cid = w.register_channel("/swimmer/pose", "cdr", sid)
        for i in range(n):
            data = serialize_message(pose_stamped(i * 0.01, np.zeros(3), np.array([1.0, 0, 0, 0])))
            w.add_message(cid, 1000 + i // 2, data, 1000 + i // 2, sequence=0)
        w.finish()
    return path


def test_repair_keeps_equal_messages_of_a_whole_file_and_of_a_damaged_one(tmp_path):
    whole = _mcap_with_equal_messages(tmp_path / "same.mcap")
    target, _, found = repair(whole)
    assert found.complete and open_bag(target).counts["/swimmer/pose"] == 100
    data = whole.read_bytes()
    (tmp_path / "magic.mcap").write_bytes(b"\x00" + data[1:])  # one bad byte in the magic
    target, _, found = repair(tmp_path / "magic.mcap")
    assert open_bag(target).counts["/swimmer/pose"] == 100 and "scan" not in found.found


def test_a_deleted_chunk_is_reported_lost_and_a_directory_is_repaired_beside_it(tmp_path):
    from mcap.reader import make_reader

    path = straight_run(tmp_path / "run.mcap", n=300, flush_interval=0.0, chunk_size=4096)
    data = path.read_bytes()
    chunks = sorted(c.chunk_start_offset for c in make_reader(io.BytesIO(data))
                    .get_summary().chunk_indexes)
    cut = data[:chunks[3]] + data[chunks[4]:]  # one chunk gone, the summary intact
    (tmp_path / "del.mcap").write_bytes(cut)
    _, _, found = repair(tmp_path / "del.mcap")
    assert not found.complete and found.expected - len(found.messages) > 0
    folder = tmp_path / "nd"
    folder.mkdir()
    (folder / "a.mcap").write_bytes(data)
    target, _, _ = repair(folder)
    assert target == tmp_path / "nd.repaired.mcap" and sorted(os.listdir(folder)) == ["a.mcap"]
    with pytest.raises(BagError, match="--in-place takes an MCAP file, not the bag directory"):
        repair(folder, in_place=True)


def test_repair_without_a_summary_says_the_loss_is_unknown_and_how_much_is_unreadable(
        tmp_path, capsys):
    from mcap.reader import make_reader

    data = straight_run(tmp_path / "run.mcap", n=400, flush_interval=0.0).read_bytes()
    chunks = sorted(c.chunk_start_offset for c in
                    make_reader(io.BytesIO(data)).get_summary().chunk_indexes)
    middle = chunks[len(chunks) // 2]
    zeroed = data[:middle] + bytes(200) + data[middle + 200:chunks[-1] + 10]  # no summary
    path = tmp_path / "zeroed.mcap"
    path.write_bytes(zeroed)
    assert cli.main(["bag", "repair", str(path)]) == 0
    out = capsys.readouterr().out
    assert "how many messages were lost cannot be known" in out
    assert "bytes are in no intact chunk" in out


def test_a_zeroed_chunk_under_an_intact_summary_is_counted_damaged_and_its_loss_reported(
        tmp_path, capsys):
    from mcap.reader import make_reader

    data = straight_run(tmp_path / "run.mcap", n=300, flush_interval=0.0, chunk_size=4096)\
        .read_bytes()
    index = sorted(make_reader(io.BytesIO(data)).get_summary().chunk_indexes,
                   key=lambda c: c.chunk_start_offset)[3]
    start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
    for name, fill in (("zeroed", bytes(end - start)), ("body", data[start:start + 9]
                                                       + bytes(end - start - 9))):
        path = tmp_path / f"{name}.mcap"
        path.write_bytes(data[:start] + fill + data[end:])
        _, _, found = repair(path)
        assert found.damaged_chunks == 1 and not found.complete
        assert found.expected - len(found.messages) > 0
    assert cli.main(["bag", "repair", str(tmp_path / "zeroed.mcap"), "-o",
                     str(tmp_path / "z2.mcap")]) == 0
    assert "1 damaged chunks skipped" in capsys.readouterr().out


def test_repair_reads_the_input_once_and_reports_what_a_plain_read_meets(tmp_path, monkeypatch):
    from superhelix_ros.bag import reader

    path = straight_run(tmp_path / "run.mcap", n=300, flush_interval=0.0)
    data = path.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[:len(data) // 2])
    plain = open_bag(tmp_path / "cut.mcap").warnings
    opened = []
    real = reader.open_bag
    monkeypatch.setattr(reader, "open_bag", lambda p: opened.append(Path(p)) or real(p))
    target, bag, _ = repair(tmp_path / "cut.mcap")
    assert bag.warnings == plain and "ends early (no footer" in plain[0]
    assert all(p.name.endswith(".repair") for p in opened) and len(opened) == 1


def test_repair_trusts_the_summary_only_when_its_crc_checks_and_drops_copied_chunks(
        tmp_path, capsys):
    """A flipped message count in the summary, a flipped leading magic, a chunk copied twice
    (issue 13): the count is not believed, the summary is still found from the footer, and
    the copies outside the index are dropped."""
    import struct

    from mcap.reader import make_reader

    path = straight_run(tmp_path / "run.mcap", n=300, flush_interval=0.0, chunk_size=4096)
    data = path.read_bytes()
    summary = make_reader(io.BytesIO(data)).get_summary()
    count = summary.statistics.message_count
    pos = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]  # the footer's summary_start
    while data[pos] != 0x0B:  # walk the summary records to the Statistics one
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    assert struct.unpack_from("<Q", data, pos + 9)[0] == count
    flipped = bytearray(data)
    flipped[pos + 9 + 2] ^= 0xFF  # the Statistics record's message_count
    (tmp_path / "stats.mcap").write_bytes(bytes(flipped))
    _, _, found = repair(tmp_path / "stats.mcap")
    assert found.summary == "damaged" and found.expected is None
    assert len(found.messages) == count
    magic = bytearray(data)
    magic[2] ^= 0xFF
    (tmp_path / "magic.mcap").write_bytes(bytes(magic))
    target, _, found = repair(tmp_path / "magic.mcap")
    assert found.summary == "checked" and len(found.messages) == count
    assert open_bag(target).topic_metadata("superhelix_ros")  # the metadata record kept
    chunks = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    copied = data[:chunks[4]] + data[chunks[3]:chunks[4]] + data[chunks[4]:]
    (tmp_path / "copied.mcap").write_bytes(copied)
    assert cli.main(["bag", "repair", str(tmp_path / "copied.mcap")]) == 0
    out = capsys.readouterr().out
    _, _, found = repair(tmp_path / "copied.mcap", output=tmp_path / "c2.mcap")
    assert len(found.messages) == count and found.extra > 0 and not found.complete
    assert f"{found.extra} copies of messages outside the file's index dropped" in out


def test_analyze_reports_every_swimmer_of_a_swarm_bag(tmp_path, capsys):
    path = tmp_path / "swarm.mcap"
    bag = BagWriter(path)
    velocities = {0: np.array([1e-6, 0, 0]), 1: np.array([0, -2e-6, 0]), 2: np.zeros(3)}
    for k in velocities:
        bag.add_topic(f"/swimmer_{k}/pose", "geometry_msgs/msg/PoseStamped", [STATE])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for i in range(50):
        t = i / 50
        for k, v in velocities.items():
            bag.write(f"/swimmer_{k}/pose",
                      serialize_message(pose_stamped(t, np.array([k * 1e-4, 0, 0]) + v * t, q)),
                      1_700_000_000_000_000_000 + int(t * 1e9))
    bag.close()
    out = summarize(load(path, clouds="none"))
    assert sorted(out["swimmers"]) == [f"/swimmer_{k}/pose" for k in velocities]
    for k, v in velocities.items():
        got = out["swimmers"][f"/swimmer_{k}/pose"]["mean_lab_velocity"]
        assert np.allclose(got, v, atol=1e-12)
    assert cli.main(["analyze", str(path)]) == 0
    text = capsys.readouterr().out
    assert "swimmer_1    <U> lab" in text and "(poses on /swimmer_2/pose)" in text


def test_a_recording_path_the_system_refuses_is_one_line_naming_its_length(tmp_path):
    # a live bag_path change of 300 characters killed the node (OSError, not BagError)
    from superhelix_ros.bag.writer import check_new_bag

    with pytest.raises(BagError, match=r"\(\d+ characters\): File name too long: allowed"):
        check_new_bag(tmp_path / ("a" * 300 + ".mcap"))


def test_a_writer_never_truncates_a_file_created_after_its_check(tmp_path):
    # two writers that pass the existence check at the same instant: the second is refused
    from superhelix_ros.bag.writer import _create

    path = tmp_path / "run.mcap"
    path.write_bytes(b"recorded")
    with pytest.raises(BagError, match="created by another writer just now"):
        _create(path)
    assert path.read_bytes() == b"recorded"
    dangling = tmp_path / "gone.mcap"
    dangling.symlink_to(tmp_path / "missing" / "x.mcap")
    with pytest.raises(BagError, match="is a symbolic link to .*which does not exist"):
        BagWriter(dangling)


def test_a_plot_is_never_written_over_the_bag_it_shows(tmp_path, capsys):
    path = straight_run(tmp_path / "run.mcap", n=20)
    before = path.read_bytes()
    (tmp_path / "link.png").symlink_to(path)
    os.link(path, tmp_path / "hard.png")
    for target, words in ((tmp_path / "link.png", "is the bag's own file"),
                          (tmp_path / "hard.png", "is the bag's own file"),
                          (tmp_path, "is a directory: allowed a PNG file path")):
        code, _, err = run_cli(capsys, "analyze", str(path), "--plot", str(target))
        assert code == 2 and words in err and err.count("\n") == 1
    assert path.read_bytes() == before


def test_deeply_nested_yaml_is_one_line_not_a_recursion_error(tmp_path):
    from superhelix_ros.layouts import load_layout
    from superhelix_ros.model import SuperhelixError

    layout = tmp_path / "deep.yaml"
    layout.write_text("swimmers: " + "[" * 1000 + "]" * 1000)
    with pytest.raises(SuperhelixError, match="malformed layout .*deep.yaml: nested too deep"):
        load_layout(layout)
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("a: " + "[" * 1000 + "]" * 1000)
    with pytest.raises(BagError, match=r"metadata.yaml \(nested too deeply\)"):
        open_bag(bag)


def test_a_repair_keeps_the_input_files_permissions(tmp_path):
    path = straight_run(tmp_path / "run.mcap", n=50)
    path.chmod(0o640)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    for in_place in (False, True):
        target, _, _ = repair(path, in_place=in_place)
        assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_a_device_given_as_a_bag_is_called_what_it_is(capsys):
    code, _, err = run_cli(capsys, "analyze", "/dev/zero")
    assert code == 2 and "is neither a file nor a directory (a device or a pipe)" in err
