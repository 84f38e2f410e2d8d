"""Recordings: a run as an MCAP file that ROS 2 tools read as a bag, and reading it back."""

import logging
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from plugwork.app.cli import main
from plugwork.control import PAPER_STACK
from plugwork.examples import load_example
from plugwork.record import Recorder, RecordError, RecordPlugin
from plugwork.record.replay import read_recording
from plugwork.runtime import ControllerPlugin, Runtime
from plugwork.sim import PlantConfig
from plugwork.sim.rig import VirtualRig


def _recorded_run(catalog, path, *, insert_at=0.5, duration=1.5):
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    record = RecordPlugin(Recorder(path))
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), record]).start()
    rt.run(insert_at)
    rig.insert("extra", "joint_elbow_m", "fore_link", "output")  # nobody tells the runtime
    rt.run(duration - insert_at)
    joints = [j.name for j in rt.robot.joints]
    rt.stop()
    return rt, record.summary, joints


def _messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        return header, summary, list(reader.iter_decoded_messages(log_time_order=False))


@pytest.mark.parametrize("ring_dof", [32, 4])  # 4: the 5-DOF arm after the plug needs a ring of its own
def test_a_recorded_hot_plug_reads_back_as_a_ros2_bag(catalog, tmp_path, monkeypatch, ring_dof):
    monkeypatch.setattr("plugwork.record.recorder.RING_DOF", ring_dof)
    path = tmp_path / "run.mcap"
    rt, summary, joints_after = _recorded_run(catalog, path)
    assert summary.stopped == "" and summary.lost_cycles == 0 and summary.cycles == rt.stats.cycles == 1500
    header, mcap_summary, messages = _messages(path)
    assert header.profile == "ros2"
    types = {c.topic: mcap_summary.schemas[c.schema_id].name for c in mcap_summary.channels.values()}
    assert types["/joint_states"] == "sensor_msgs/msg/JointState" and types["/tf"] == "tf2_msgs/msg/TFMessage"
    assert types["/robot_description"] == "std_msgs/msg/String" and types["/plugwork/events"] == "std_msgs/msg/String"
    for channel in mcap_summary.channels.values():  # the ros2 profile requires each channel's QoS
        assert channel.message_encoding == "cdr" and "reliability" in channel.metadata["offered_qos_profiles"]

    by_topic: dict[str, list] = {}
    for _, channel, message, ros in messages:
        by_topic.setdefault(channel.topic, []).append((message, ros))
    states = by_topic["/joint_states"]
    assert len(states) == 1500 and [m.sequence for m, _ in states] == list(range(1500))  # one per cycle, none lost
    for topic, items in by_topic.items():  # stamps monotonic, the header's stamp the log time
        times = [m.log_time for m, _ in items]
        assert times == sorted(times), topic
    stamps = np.array([m.log_time for m, _ in states])
    assert np.allclose(np.diff(stamps), 1e6, atol=2)  # the loop's 1 ms, in ns
    first, last = states[0][1], states[-1][1]
    assert first.header.stamp.sec * 10**9 + first.header.stamp.nanosec == states[0][0].log_time
    assert len(first.name) == 4 and list(last.name) == joints_after and len(last.position) == 5
    assert np.isfinite(last.effort).all() and np.abs(last.effort).max() > 0.1  # the drives' torque holding the arm up

    # the description again after the reconfiguration, with the new joint; the transforms follow
    descriptions = [ros.data for _, ros in by_topic["/robot_description"]]
    assert len(descriptions) == 2 and descriptions[0].count('type="revolute"') == 4
    new_joint = (set(joints_after) - set(first.name)).pop()
    assert f'<joint name="{new_joint}" type="revolute">' in descriptions[1] and new_joint not in descriptions[0]
    change = by_topic["/robot_description"][1][0].log_time
    moving = {t.child_frame_id for m, ros in by_topic["/tf"] if m.log_time > change for t in ros.transforms}
    assert len(moving) == 5 and len(by_topic["/tf"]) == 150  # every 10th cycle
    events = [ros.data for _, ros in by_topic["/plugwork/events"]]
    assert '"event": "started"' in events[0] and any('"event": "reconfigured"' in e and "4 -> 5 DOF" in e for e in events)
    commands = by_topic["/plugwork/joint_commands"]
    assert len(commands) == 1500 and not any(ros.position for _, ros in commands)
    held = [ros for m, ros in commands if states[0][0].log_time + 0.52e9 < m.log_time < change]
    assert held and all(np.allclose(ros.effort, 0.0) for ros in held)  # drives hold: no torque was commanded


def test_a_full_disk_stops_the_recording_not_the_robot(catalog, caplog):
    caplog.set_level(logging.WARNING, "plugwork.record")
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    record = RecordPlugin(Recorder("/dev/full"))  # every write fails with ENOSPC
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), record]).start()
    rt.run(2.0)
    rt.stop()
    assert rt.stats.cycles == 2000 and not rt.holding
    assert "No space left on device" in record.summary.stopped
    said = [r.getMessage() for r in caplog.records if r.name == "plugwork.record"]
    assert len(said) == 1 and said[0].startswith("recording stopped: cannot write /dev/full") and "runs on" in said[0]


def test_a_writer_that_dies_stops_the_recording_not_the_robot(catalog, caplog, tmp_path):
    caplog.set_level(logging.WARNING, "plugwork.record")
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig())
    record = RecordPlugin(Recorder(tmp_path / "run.mcap"))
    rt = Runtime(rig, catalog, [ControllerPlugin(PAPER_STACK), record]).start()
    rt.run(0.5)
    record.recorder._process.kill()  # the writer process is killed (out of memory, a person)
    rt.run(2.5)
    rt.stop()
    assert rt.stats.cycles == 3000 and not rt.holding
    assert record.summary.stopped.startswith("the writer process ended early")
    said = [r.getMessage() for r in caplog.records if r.name == "plugwork.record"]
    assert len(said) == 1 and "the writer process ended (exit code -9); the robot runs on" in said[0]


def test_a_recording_cut_short_reads_up_to_where_it_ends(catalog, tmp_path):
    path = tmp_path / "run.mcap"
    _recorded_run(catalog, path, insert_at=3.0, duration=4.0)
    whole = read_recording(path)
    assert whole.complete and whole.cycles == 4000 and [d for _, d in whole.models] == [4, 5]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # a run killed halfway through writing
    part = read_recording(cut)
    assert not part.complete and 0 < part.cycles < 4000 and part.cycle_gaps == 0
    assert part.models[0][1] == 4 and "ENDS EARLY" in part.summary()


def test_a_recording_names_the_file_it_cannot_use(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    with pytest.raises(RecordError, match="cannot record to .*file/nowhere.mcap"):  # a file where a folder should be
        Recorder(tmp_path / "file" / "nowhere.mcap")
    (tmp_path / "notes.mcap").write_text("not a recording\n")
    with pytest.raises(RecordError, match="notes.mcap is not a readable MCAP recording"):
        read_recording(tmp_path / "notes.mcap")
    assert main(["run", "--example", "arm4_pen", "--record", str(tmp_path / "run.bag")]) == 2
    assert "a recording is an .mcap file" in capsys.readouterr().err


def test_sim_and_run_record_from_the_command_line(tmp_path, capsys):
    assert main(["sim", "--example", "arm4_pen", "--offset", "0.05,0,0", "--duration", "0.5",
                 "--record", str(tmp_path / "sim.mcap")]) == 0
    assert "recorded 500 cycles to" in capsys.readouterr().out
    sim = read_recording(tmp_path / "sim.mcap")
    assert sim.cycles == 500 and sim.counts["/tf"] == 50 and [d for _, d in sim.models] == [4]
    assert main(["run", "--example", "arm4_pen", "--duration", "1", "--event", "0.4:unplug:pen",
                 "--record", str(tmp_path / "run.mcap"), "--json"]) == 0
    run = read_recording(tmp_path / "run.mcap")
    assert run.cycles == 1000 and run.cycle_gaps == 0
    assert main(["replay", str(tmp_path / "run.mcap")]) == 0
    out = capsys.readouterr().out
    assert "1000 cycles of joint states, none missing" in out and "/joint_states" in out


def test_a_served_robot_records_the_services_events_and_every_cycle(catalog, tmp_path):
    from fastapi.testclient import TestClient

    from plugwork.service.api import create_app
    from plugwork.service.host import RobotHost

    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile="ideal"))
    host = RobotHost(rig, catalog, rig=rig, record=tmp_path / "serve.mcap").start()
    auth = {"Authorization": "Bearer t0ken-for-the-test"}
    try:
        with TestClient(create_app(host, "t0ken-for-the-test"), base_url="http://127.0.0.1") as client:
            assert client.post("/api/v1/mode", json={"mode": "running"}, headers=auth).status_code == 200
            assert client.post("/api/v1/rig/plug", json={"label": "side", "module": "joint_straight_m", "parent": "base",
                                                          "connector": "branch_2"}, headers=auth).status_code == 200
            end = time.monotonic() + 10
            while host.rt.robot.dof != 5 or host.mode != "held":
                assert time.monotonic() < end, "the plugged joint was not modelled"
                time.sleep(0.05)
    finally:
        host.stop()
    summary = host.recording.summary
    assert summary.stopped == "" and summary.lost_cycles == 0 and summary.cycles == host.rt.stats.cycles
    replay = read_recording(tmp_path / "serve.mcap")
    assert replay.cycle_gaps == 0 and [d for _, d in replay.models] == [4, 5]
    kinds = [k for _, k, _ in replay.events]
    for kind in ("started", "reconfigured", "held"):
        assert kind in kinds
    assert ("mode", "mode: held → running") in [(k, m) for _, k, m in replay.events]  # the service's own events too


def _foxglove_client(port: int, want: dict[str, int], timeout: float = 20.0) -> tuple[dict, dict[str, list]]:
    """A viewer speaking Foxglove's WebSocket protocol: the advertised channels, then `want`
    messages of each topic, decoded from CDR with the advertised schemas."""
    import asyncio
    import json
    import struct

    import websockets
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    topics = set(want)

    async def view():
        # the server answers a close late while it streams: a viewer does not wait (10 s by default)
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], close_timeout=0.2) as ws:
            info = json.loads(await ws.recv())
            assert info["op"] == "serverInfo" and info["name"] == "plugwork"
            channels = {}
            while set(channels) < topics:
                m = json.loads(await ws.recv())
                if m["op"] == "advertise":
                    channels.update({c["topic"]: c for c in m["channels"]})
            subs = {k + 1: channels[t] for k, t in enumerate(sorted(topics))}
            await ws.send(json.dumps({"op": "subscribe",
                                      "subscriptions": [{"id": i, "channelId": c["id"]} for i, c in subs.items()]}))
            decode = {i: DecoderFactory().decoder_for(c["encoding"], Schema(
                id=i, name=c["schemaName"], encoding=c["schemaEncoding"], data=c["schema"].encode())) for i, c in subs.items()}
            got: dict[str, list] = {t: [] for t in topics}
            while any(len(got[t]) < n for t, n in want.items()):  # kept as they come, decoded after
                m = await ws.recv()
                if isinstance(m, bytes) and m[0] == 1:  # message data: opcode, subscription, log time, payload
                    sub, log_time = struct.unpack_from("<IQ", m, 1)
                    got[subs[sub]["topic"]].append((sub, log_time, m[13:]))
            return channels, {t: [(time, decode[sub](data)) for sub, time, data in v] for t, v in got.items()}

    return asyncio.run(asyncio.wait_for(view(), timeout))


def test_a_foxglove_viewer_sees_the_served_robot_live(catalog):
    from plugwork.service.host import RobotHost

    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(profile="ideal"))
    host = RobotHost(rig, catalog, rig=rig, foxglove=("127.0.0.1", 0)).start()
    try:
        port = host.recording.recorder.live_port
        channels, got = _foxglove_client(port, {"/joint_states": 50, "/tf": 5, "/robot_description": 1})
    finally:
        host.stop()
    assert channels["/joint_states"]["schemaName"] == "sensor_msgs/msg/JointState"
    assert channels["/robot_description"]["encoding"] == "cdr" and channels["/tf"]["schemaEncoding"] == "ros2msg"
    states = [m for _, m in got["/joint_states"]]
    assert all(list(s.name) == [j.name for j in host.rt.robot.joints] and len(s.position) == 4 for s in states)
    times = [t for t, _ in got["/joint_states"]]
    assert times == sorted(times) and 0.5e6 < np.median(np.diff(times)) < 2e6  # every cycle, 1 ms apart
    urdf = got["/robot_description"][0][1].data  # sent again for a viewer that came late
    assert urdf.startswith("<?xml") and urdf.count('type="revolute"') == 4
    assert {t.child_frame_id for _, m in got["/tf"] for t in m.transforms} >= {"A_m1_distal", "A_m2_distal"}
    assert host.recording.summary.path is None and host.recording.summary.stopped == ""


def test_a_live_view_on_a_port_in_use_is_refused_by_name(catalog):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(RecordError, match=f"cannot record a live view on 127.0.0.1:{port}"):
            Recorder(None, live=("127.0.0.1", port))


def test_a_killed_run_leaves_a_whole_recording_of_what_it_ran(tmp_path):
    import signal
    import subprocess
    import sys

    path = tmp_path / "run.mcap"
    run = subprocess.Popen([sys.executable, "-m", "plugwork", "run", "--example", "arm4_pen", "--duration", "60",
                            "--realtime", "--record", str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    end = time.monotonic() + 60
    while not path.exists() or path.stat().st_size < 20_000:  # its first chunk written: the loop runs
        assert run.poll() is None and time.monotonic() < end, run.stderr.read() if run.poll() is not None else "slow"
        time.sleep(0.1)
    time.sleep(1.5)
    run.send_signal(signal.SIGKILL)  # the loop's process dies at once: no stop, no summary from it
    run.wait()
    end = time.monotonic() + 30
    while True:  # its writer process finishes the file with what the shared ring held
        replay = read_recording(path)
        if replay.complete or time.monotonic() > end:
            break
        time.sleep(0.2)
    assert replay.complete and replay.cycles > 1000 and replay.cycle_gaps == 0
    assert [d for _, d in replay.models] == [4]
